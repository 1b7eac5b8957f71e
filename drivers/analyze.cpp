// `shaker analyze FILE ...`: analyses of run outputs, printed as JSON and written back under
// /analysis (core/study/analyze.hpp).
#include "core/study/analyze.hpp"

#include <iostream>
#include <memory>

#include "drivers/commands.hpp"

namespace shaker {

std::function<int()> add_analyze_command(CLI::App& app) {
  struct Flags {
    std::vector<std::string> files;
    study::AnalyzeOptions o;
    std::vector<double> ve_window;
    bool no_write = false, keep_offset = false, json = false;
  };
  auto f = std::make_shared<Flags>();
  CLI::App* sub =
      app.add_subcommand("analyze",
                         "Analyse run outputs (relaxation, h(r,t) extrema, v_E, exponents, slit "
                         "fits); JSON on stdout, results into /analysis");
  sub->add_option("files", f->files, "Run outputs (.h5)")->required()->expected(1, -1);
  sub->add_option(
      "--reference", f->o.references,
      "Steady bulk runs used only as references (S(k->0), D at A_I and A_F; bulk limit)");
  sub->add_option("--ve-window", f->ve_window, "Time window t1 t2 of the v_E fit (tau0)")
      ->expected(2);
  sub->add_option("--crossover", f->o.crossover,
                  "Split of the short/long-time regimes (tau0; default: the temperature's "
                  "relaxation time when its fit is good, else the split of least chi^2)")
      ->check(CLI::Range(0.0, 1e9));
  sub->add_option("--r-min", f->o.extremum.r_min, "Extremum search beyond this r (sigma)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1e6));
  sub->add_option("--n-sigma", f->o.extremum.n_sigma,
                  "Significance of an extremum: |h_E| / its error from the realizations' scatter")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  sub->add_option("--curvature-sigma", f->o.extremum.curvature_sigma,
                  "Significance of the fitted curvature's sign at an extremum")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  sub->add_option("--width-factor", f->o.extremum.width_factor,
                  "Quadratic fit half window / the extremum's half width at half height")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 10.0));
  sub->add_option("--half-width", f->o.extremum.half_width,
                  "Files without Delta h (no baseline): half width of the smoothing and "
                  "quadratic fit (sigma)")
      ->capture_default_str()
      ->check(CLI::Range(0.01, 1e6));
  sub->add_flag("--keep-offset", f->keep_offset,
                "Files without Delta h: do not subtract the O(1/N) offset of h(r)");
  sub->add_flag("--json", f->json,
                "The JSON is always printed on stdout (accepted for symmetry with the other "
                "commands)");
  sub->add_option("--te-half-width", f->o.slit.te_half_width,
                  "Half width for the extrema of Delta P_wall (tau0)");
  sub->add_option("--te-n-sigma", f->o.slit.te_n_sigma,
                  "Significance of an extremum of Delta P_wall")
      ->capture_default_str();
  sub->add_option("--sound-kl-max", f->o.sound.kl_max,
                  "Sound: the relaxation-model fit uses the shells with k l <= this (l the mean "
                  "free path)")
      ->capture_default_str()
      ->check(CLI::Range(1e-3, 10.0));
  sub->add_flag("--no-write", f->no_write, "Do not write /analysis into the files");
  return [f]() {
    if (f->ve_window.size() == 2) {
      f->o.ve_t_min = f->ve_window[0];
      f->o.ve_t_max = f->ve_window[1];
    }
    f->o.write = !f->no_write;
    f->o.extremum.subtract_offset = !f->keep_offset;
    std::cout << study::analyze_files(f->files, f->o).dump(2) << std::endl;
    return 0;
  };
}

}  // namespace shaker
