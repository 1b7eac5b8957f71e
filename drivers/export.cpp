// `shaker export FILE.h5 --format gsd|xyz|lammps-dump`: the frames of a run for viewers
// (OVITO) and analysis tools, written by python/shaker_export.py with the formats' own
// libraries (gsd for GSD); docs/visualize.md.
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <stdexcept>

#include "core/study/studies.hpp"
#include "drivers/commands.hpp"

namespace shaker {

std::function<int()> add_export_command(CLI::App& app) {
  struct Flags {
    std::string file, format, out, python = "/usr/bin/python3", scripts;
    bool overwrite = false;
  };
  auto f = std::make_shared<Flags>();
  CLI::App* sub = app.add_subcommand(
      "export", "Write the stored frames of a run (box, positions, velocities, per-particle "
                "fields) as GSD, extended XYZ or a LAMMPS dump, for OVITO and other tools");
  sub->add_option("file", f->file, "A shaker output (.h5)")->required()->check(CLI::ExistingFile);
  sub->add_option("--format", f->format, "gsd | xyz | lammps-dump")
      ->required()
      ->check(CLI::IsMember({"gsd", "xyz", "lammps-dump"}));
  sub->add_option("--out,-o", f->out,
                  "Output file [default: FILE with .gsd, .xyz or .dump for .h5]");
  sub->add_flag("--overwrite", f->overwrite, "Replace an existing output file");
  sub->add_option("--python", f->python, "Python with h5py, numpy and gsd")->capture_default_str();
  sub->add_option("--scripts", f->scripts,
                  "Directory of shaker_export.py (default: found from the executable)");
  return [f]() {
    // Refused here, before Python starts: a directory as the output, an existing output
    // without --overwrite (the script checks the same).
    static const std::map<std::string, std::string> ext = {
        {"gsd", ".gsd"}, {"xyz", ".xyz"}, {"lammps-dump", ".dump"}};
    const std::filesystem::path target =
        f->out.empty() ? std::filesystem::path(f->file).replace_extension(ext.at(f->format))
                       : std::filesystem::path(f->out);
    std::error_code ec;
    if (std::filesystem::is_directory(target, ec))
      throw std::runtime_error("export output '" + target.string() +
                               "' is a directory: give a file name with --out");
    if (!f->overwrite && std::filesystem::exists(target, ec))
      throw std::runtime_error("export output '" + target.string() +
                               "' already exists; pass --overwrite to replace it");
    const std::string dir = f->scripts.empty() ? study::find_script_dir() : f->scripts;
    auto q = [](const std::string& s) {
      std::string r = "'";
      for (char c : s) r += c == '\'' ? std::string("'\\''") : std::string(1, c);
      return r + "'";
    };
    std::string cmd = q(f->python) + " " + q((std::filesystem::path(dir) / "shaker_export.py").string()) +
                      " " + q(f->file) + " --format " + q(f->format);
    if (!f->out.empty()) cmd += " --out " + q(f->out);
    if (f->overwrite) cmd += " --overwrite";
    const int rc = std::system(cmd.c_str());
    return rc == 0 ? 0 : 1;
  };
}

}  // namespace shaker
