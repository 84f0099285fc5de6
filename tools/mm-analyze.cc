// mm-analyze: what a built model is worth. The subspace analysis of seed paper section 2.5 (principal
// angles between the expression and identity subspaces, the residual-variance ratio, both with a control
// set of identities) and the quality curves of 3DMM papers (compactness, leave-one-out generalisation).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "builder/analysis/analysis.h"
#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/model_file.h"
#include "tools/cli.h"

namespace {

constexpr const char* kUsage = R"(Usage: mm-analyze --subspace-angle MODEL.h5 [--json OUT.json] [--control-size N]
       mm-analyze --quality MODEL.h5 -o DIR [--max-held-out N] [--curve-points N])";
constexpr const char* kDescription =
    R"(Analyses a model file written by mm-build (it needs the identity and expression examples' coefficients of
/reanimate; with all components kept they give back every example exactly). Both analyses may be asked
for in one run.

--subspace-angle   seed paper section 2.5: principal angles (Bjorck and Golub) between the span of the
                   expression examples minus their mean (E) and of the identities minus theirs (P); the
                   same for a control set C of identities held out of P (evenly spread over the list; as
                   many as there are expressions, at most a quarter of the identities), E and C each
                   against the PCA of the identities outside C; the residual-variance ratio var(R)/var(E)
                   of E after projection onto the identity subspace, and the control's. Prints a table
                   next to the paper's figures (74 vs 45 degrees; 0.46 vs 0.15).
--quality          writes DIR/compactness.png (variance explained against the number of components:
                   identity shape, identity colour, expression shape), DIR/generalisation.png (leave-one-
                   out: mean per-vertex distance in mm of each held-out example to its reconstruction from
                   the PCA of the others, against the number of components, identities and expressions)
                   and DIR/quality.json with every curve.)";
constexpr const char* kFooter = "Exit status: 0 on success, 1 for a bad or unsuitable model file, 2 on bad usage.";

std::string Fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string Pad(const std::string& s, std::size_t width) {
  return s.size() >= width ? s + " " : s + std::string(width - s.size(), ' ');
}

void PrintAngleRow(const std::string& name, const mm::AngleStatistics& a, const std::string& paper) {
  std::cout << "  " << Pad(name, 34) << Pad(std::to_string(a.dim_a) + " x " + std::to_string(a.dim_b), 10)
            << Pad(Fixed(a.smallest_deg, 1), 10) << Pad(Fixed(a.median_deg, 1), 8) << Pad(Fixed(a.mean_deg, 1), 8)
            << Pad(Fixed(a.largest_deg, 1), 9) << paper << "\n";
}

void PrintRatioRow(const std::string& name, double ratio, const std::string& paper) {
  std::cout << "  " << Pad(name, 79) << Pad(Fixed(ratio, 3), 9) << paper << "\n";
}

void PrintSubspaceTable(const std::string& path, const mm::SubspaceAnalysis& s) {
  std::cout << path << ": " << s.num_expressions << " expressions (E), " << s.num_identities << " identities (P), "
            << s.num_coordinates << " coordinates; control set C: " << s.control_indices.size() << " identities (";
  for (std::size_t i = 0; i < s.control_labels.size(); ++i) std::cout << (i ? ", " : "") << s.control_labels[i];
  std::cout << ")\n\nPrincipal angles (degrees)\n";
  std::cout << "  " << Pad("", 34) << Pad("dims", 10) << Pad("smallest", 10) << Pad("median", 8) << Pad("mean", 8)
            << Pad("largest", 9) << "paper\n";
  PrintAngleRow("E vs P (all identities)", s.expression_vs_identity, Fixed(mm::kPaperExpressionAngleDeg, 0));
  PrintAngleRow("E vs P \\ C", s.expression_vs_remaining, "");
  PrintAngleRow("control: C vs P \\ C", s.control_vs_remaining, Fixed(mm::kPaperControlAngleDeg, 0));
  if (s.control_vs_remaining.dim_a < s.expression_vs_remaining.dim_a) {
    PrintAngleRow("E (leading " + std::to_string(s.control_vs_remaining.dim_a) + ") vs P \\ C",
                  s.expression_leading_vs_remaining, "");
  }
  std::cout << "\nResidual-variance ratio var(R) / var(set)\n";
  PrintRatioRow("E projected onto P (all identities)", s.residual_ratio, Fixed(mm::kPaperResidualRatio, 2));
  PrintRatioRow("E projected onto P \\ C", s.residual_ratio_vs_remaining, "");
  PrintRatioRow("control: C projected onto P \\ C", s.control_residual_ratio, Fixed(mm::kPaperControlResidualRatio, 2));
  std::cout << "\nThe paper gives one angle per pair without saying which; we take it to be \"largest\", the angle\n"
               "between subspaces as MATLAB's subspace() defines it (90 = orthogonal). Compare a pair's angles only\n"
               "at equal dimensions. The ratio is the share of a set's variance the identity subspace cannot explain\n"
               "(0 = inside it, 1 = orthogonal to it).\n";
}

void PrintQualitySummary(const mm::QualityAnalysis& q, const std::string& dir) {
  for (const mm::CompactnessCurve& c : q.compactness) {
    // The fewest components that explain 90 % and 99 % of the variance.
    auto needed = [&](double fraction) {
      for (Eigen::Index k = 0; k < c.explained.size(); ++k) {
        if (c.explained(k) >= fraction - 1e-12) return static_cast<int>(k);
      }
      return static_cast<int>(c.explained.size() - 1);
    };
    std::cout << "  compactness " << Pad(c.name + ":", 18) << c.variance.size()
              << " components; 90 % of the variance in " << needed(0.9) << ", 99 % in " << needed(0.99) << "\n";
  }
  for (const mm::GeneralisationCurve& g : q.generalisation) {
    std::cout << "  generalisation " << Pad(g.name + ":", 18) << g.held_out.size() << " of " << g.num_examples
              << " held out; mean per-vertex error " << Fixed(g.mean_distance_mm.front(), 3)
              << " mm with the mean only, " << Fixed(g.mean_distance_mm.back(), 3) << " mm with " << g.components.back()
              << " components";
    if (!g.final_distance_mm.empty()) {
      const auto worst = std::max_element(g.final_distance_mm.begin(), g.final_distance_mm.end());
      const std::size_t at = static_cast<std::size_t>(worst - g.final_distance_mm.begin());
      std::cout << " (worst: " << (at < g.labels.size() ? g.labels[at] : std::to_string(g.held_out[at])) << ", "
                << Fixed(*worst, 3) << " mm)";
    }
    std::cout << "\n";
  }
  std::cout << "  wrote " << dir << "/compactness.png, " << dir << "/generalisation.png, " << dir << "/quality.json\n";
}

struct AnalyzeCommand {
  bool subspace = false, quality = false;
  std::vector<std::string> positionals;
  std::string model_path, json_path, output_dir;
  mm::SubspaceAnalysisOptions subspace_options;
  mm::QualityOptions quality_options;
};

// The command line, checked; nothing when the help was asked for.
std::optional<AnalyzeCommand> ParseCommand(const std::vector<std::string>& args) {
  AnalyzeCommand c;
  const bool& subspace = c.subspace;
  const bool& quality = c.quality;
  const mm::SubspaceAnalysisOptions& subspace_options = c.subspace_options;
  const mm::QualityOptions& quality_options = c.quality_options;
  mm::cli::Parser parser("mm-analyze", kUsage, kDescription, kFooter);
  parser.Flag("--subspace-angle", &c.subspace, "the subspace analysis of section 2.5 (above)");
  parser.Flag("--quality", &c.quality, "the quality curves (above)");
  parser.Text("--json", &c.json_path, "OUT.json", "write the subspace analysis as JSON (\"-\" = standard output)");
  parser.Int("--control-size", &c.subspace_options.control_size, mm::cli::IntegersFrom(0), "N",
             "size of the control set (default: automatic as above; N >= 2)");
  parser.Text("-o,--output", &c.output_dir, "DIR", "output directory of --quality (created if missing)");
  parser.Int("--max-held-out", &c.quality_options.generalisation.max_held_out, mm::cli::IntegersFrom(0), "N",
             "hold out only N examples, spread evenly (default 0 = every example)");
  parser.Int("--curve-points", &c.quality_options.generalisation.max_curve_points, mm::cli::IntegersFrom(0), "N",
             "measure the error at N component counts, spread evenly (default 40; 0 = every\n"
             "count; the time grows with N: 200 identities of 62 000 vertices, ~1 min at 40)");
  parser.Positionals("MODEL.h5", &c.positionals);
  if (!parser.Parse(args)) return std::nullopt;
  if (c.positionals.size() > 1) throw parser.Error("one MODEL.h5 only, found also \"" + c.positionals[1] + "\"");
  if (!c.positionals.empty()) c.model_path = c.positionals[0];
  if (!subspace && !quality) throw parser.Error("say what to analyse: --subspace-angle and/or --quality");
  if (c.model_path.empty()) throw parser.Error("no MODEL.h5 given");
  if (quality && c.output_dir.empty()) throw parser.Error("--quality needs -o DIR");
  if (!quality && !c.output_dir.empty()) throw parser.Error("-o DIR is for --quality");
  if (!subspace && !c.json_path.empty())
    throw parser.Error("--json is for --subspace-angle (--quality writes DIR/quality.json)");
  subspace_options.Check();  // an OptionsError is a usage error (CheckUsage in main)
  quality_options.Check();
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  return mm::cli::RunMain("mm-analyze", argc, argv, [](const std::vector<std::string>& args) {
    const std::optional<AnalyzeCommand> command = mm::cli::CheckUsage([&] { return ParseCommand(args); });
    if (!command) return mm::cli::kExitOk;
    const bool subspace = command->subspace, quality = command->quality;
    const std::string& model_path = command->model_path;
    const std::string& json_path = command->json_path;
    const std::string& output_dir = command->output_dir;
    const mm::SubspaceAnalysisOptions& subspace_options = command->subspace_options;
    const mm::QualityOptions& quality_options = command->quality_options;

    const mm::ModelFile model = mm::ReadModelFile(model_path);
    // A model that keeps fewer components than examples - 1 gives back projections of the examples, not the
    // examples: every figure then describes the truncated model.
    if (model.extension) {
      const auto note = [&](const char* what, int components, std::size_t examples) {
        if (examples >= 2 && components < static_cast<int>(examples) - 1) {
          std::cout << "note: the " << what << " block keeps " << components << " components for " << examples
                    << " examples: the analysis sees their projections onto it\n";
        }
      };
      note("shape", model.shape.num_components(), model.extension->identity_examples.size());
      if (model.expression) {
        note("expression", model.expression->num_components(), model.extension->expression_examples.size());
      }
    }
    if (subspace) {
      const mm::SubspaceAnalysis s = mm::AnalyzeModelSubspaces(model, model_path, subspace_options);
      PrintSubspaceTable(model_path, s);
      if (json_path == "-") {
        std::cout << s.ToJson().dump(2) << "\n";
      } else if (!json_path.empty()) {
        mm::WriteFileAtomically(json_path, s.ToJson().dump(2) + "\n");
        std::cout << "  wrote " << json_path << "\n";
      }
    }
    if (quality) {
      std::error_code ec;
      std::filesystem::create_directories(output_dir, ec);
      if (!std::filesystem::is_directory(output_dir)) {
        throw mm::FormatError(output_dir, "output directory", "a directory that exists or can be created",
                              ec ? ec.message() : "not a directory");
      }
      if (subspace) std::cout << "\n";
      std::cout << model_path << ": model quality\n";
      const mm::QualityAnalysis q = mm::AnalyzeModelQuality(model, model_path, quality_options);
      mm::WriteQualityFigures(q, output_dir);
      PrintQualitySummary(q, output_dir);
    }
    return mm::cli::kExitOk;
  });
}
