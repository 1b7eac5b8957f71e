// `shaker merge`: more realizations later without rerunning (core/ensemble/merge.hpp).
#include "core/ensemble/merge.hpp"

#include <iostream>
#include <memory>

#include "drivers/commands.hpp"

namespace shaker {

std::function<int()> add_merge_command(CLI::App& app) {
  struct Flags {
    std::vector<std::string> inputs;
    std::string out;
    bool overwrite = false, json = false, quiet = false;
  };
  auto f = std::make_shared<Flags>();
  CLI::App* sub = app.add_subcommand("merge",
                                     "Combine runs of one scene into one ensemble (same result as "
                                     "one run with all their realizations)");
  sub->add_option("inputs", f->inputs,
                  "Run outputs (.h5) of the same scene: files, directories (their *.h5) or "
                  "glob patterns such as 'parts/part-*.h5' (a job array's outputs)")
      ->required()
      ->expected(1, -1);
  sub->add_option("--out,-o", f->out, "Merged output file")->required();
  sub->add_flag("--overwrite", f->overwrite, "Replace an existing output file");
  sub->add_flag("--json", f->json, "Print the merged summary JSON on stdout");
  sub->add_flag("--quiet,-q", f->quiet, "No message on stderr");
  return [f]() {
    const std::vector<std::string> inputs = ensemble::expand_merge_inputs(f->inputs, f->out);
    const nlohmann::json j = ensemble::merge_runs(inputs, f->out, f->overwrite);
    if (f->json)
      std::cout << j.dump(2) << std::endl;
    else if (!f->quiet)
      std::cerr << "shaker: merged " << inputs.size() << " runs, " << j["realizations"]
                << " realizations -> " << f->out << "\n";
    return 0;
  };
}

}  // namespace shaker
