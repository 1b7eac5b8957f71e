#pragma once
/// \file
/// The studies of immersed bodies (docs/immersed.md), beyond the reference study:
///
///   immersed-steady  two plates with inner faces D apart in a periodic box, the fluid outside
///                    them W_out wide (fixed), at A1, A2, A3: the net pressure on the plates
///                    (outer face minus inner face, measured directly) versus D, beside slits
///                    of widths D and W_out at the same amplitude: their difference
///                    P_wall(W_out) - P_wall(D) and the fit P_wall(Lx) = A + B sigma/Lx
///                    (the reference study's extrapolation) predict the same net pressure.
///   immersed-quench  the same plates after each quench of the budget, Delta P(t) for several
///                    D, beside slits of widths D and W_out quenched alike: the slit
///                    difference P_wall(t, W_out) - P_wall(t, D) and the extrapolated
///                    Delta P_wall(t, D) = P_wall(t, inf) - P_wall(t, D).
///   inclusions       two cylinders of radius R with surfaces a gap h apart, two radii: the
///                    force along their line (positive: pushed together) versus h.
///
/// A study's runs are planned here (scene overrides, as the other studies' are), its analysis
/// reads the run files and its headline picks the numbers a paper quotes.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/study/studies.hpp"

namespace shaker::study {

struct PlannedRun {
  std::string name, role;
  std::vector<std::string> sets;  ///< scene overrides (--set syntax)
};

bool is_immersed_study(StudyKind kind);
/// The runs of an immersed study at a budget (names, roles "main" / "slit", overrides).
std::vector<PlannedRun> plan_immersed_study(StudyKind kind, Budget budget);

/// Reads the study's run files (their time series) and returns the study's analysis:
/// {"immersed_steady": [...]}, {"immersed_quench": [...]} or {"inclusions": [...]}.
nlohmann::json analyse_immersed_study(const StudyPlan& plan);
/// The headline numbers of an immersed study from its analysis.
nlohmann::json immersed_headline(StudyKind kind, const nlohmann::json& analysis);

}  // namespace shaker::study
