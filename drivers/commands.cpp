#include "drivers/commands.hpp"

namespace shaker {

void register_commands(CLI::App&) {}

int run_commands(CLI::App&) { return 0; }

}  // namespace shaker
