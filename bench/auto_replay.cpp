// auto_replay: uwauto's choice (uwar::enhance::AutoChooser and MarkerTrust, as the element
// drives them) replayed on the per-frame detections of fixed-enhancer runs of one clip. Not a
// test and not a benchmark of speed: a tool to see, on recorded runs, what the chooser would
// have found against every fixed arm, without rendering or detecting again.
//
//   auto_replay FILE [key=value ...]   (AutoChooser::Config fields, e.g. probe_share=0.1;
//                                       initial=ARM by name)
//
// FILE: one line per frame and arm, "ARM FRAME TP FP N ID1 .. IDN" (ARM an uwauto arm name:
// none, clahe2, ...; TP/FP the frame's true and false detections against the truth; the ids
// the detector reported). pipelines/auto_replay.py writes it from ./uwar score's runs.
// The replay picks, per frame, the detections of the arm the chooser chose on that frame and
// gives it their reward at once (the detector is behind uwauto in the same streaming thread).
// What it cannot show: a detector's state carried from one frame to the next (uwaruco's mask
// after a probe frame), and arms that exist only as fixed elements (uwwb's colour stretch).
#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "uwar/enhance/auto.hpp"

namespace ue = uwar::enhance;

namespace {
const char *const kShort[ue::kAutoArmCount] = {"n", "c2", "c4", "d1", "d4", "s", "m", "w", "mw"};
struct Obs {
  int tp = 0, fp = 0;
  std::vector<int> ids;
  bool have = false;
};
}  // namespace

int main(int argc, char **argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: auto_replay FILE [key=value ...]\n");
    return 2;
  }
  std::ifstream in(argv[1]);
  if (!in) {
    std::fprintf(stderr, "auto_replay: cannot read %s\n", argv[1]);
    return 2;
  }
  std::vector<std::array<Obs, ue::kAutoArmCount>> frames;
  unsigned arms = 0;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::string name;
    long f;
    int tp, fp, n;
    if (!(ss >> name >> f >> tp >> fp >> n)) continue;
    const int a = ue::auto_arm_from_name(name);
    if (a < 0 || f < 0) {
      std::fprintf(stderr, "auto_replay: bad line '%s'\n", line.c_str());
      return 2;
    }
    if ((size_t) f >= frames.size()) frames.resize(f + 1);
    Obs &o = frames[f][a];
    o.tp = tp, o.fp = fp, o.have = true;
    o.ids.resize(n);
    for (int &id : o.ids) ss >> id;
    arms |= 1u << a;
  }
  for (auto &fr : frames)
    for (int a = 0; a < ue::kAutoArmCount; a++)
      if ((arms >> a) & 1u && !fr[a].have) arms &= ~(1u << a);  // an arm missing a frame is left out
  if (!arms || frames.empty()) {
    std::fprintf(stderr, "auto_replay: no arm has every frame\n");
    return 2;
  }
  ue::AutoChooser::Config c;  // as uwauto configures it at its defaults
  c.arms = arms;
  c.initial = (arms & 1u) ? ue::kAutoNone : __builtin_ctz(arms);
  // Config fields as key=value after the file (probe_share=0.05 ...), for trying other settings.
  for (int i = 2; i < argc; i++) {
    const std::string kv = argv[i];
    const size_t eq = kv.find('=');
    const std::string k = kv.substr(0, eq);
    const double v = eq == std::string::npos ? 0 : std::atof(kv.c_str() + eq + 1);
    if (k == "initial") {
      c.initial = ue::auto_arm_from_name(kv.substr(eq + 1));
      if (c.initial < 0 || !((arms >> c.initial) & 1u)) {
        std::fprintf(stderr, "auto_replay: initial '%s' is not one of the file's arms\n", kv.c_str() + eq + 1);
        return 2;
      }
    } else if (k == "probe_share") c.probe_share = v;
    else if (k == "warmup_share") c.warmup_share = v;
    else if (k == "early_share") c.early_share = v;
    else if (k == "warmup") c.warmup = (int) v;
    else if (k == "decay") c.decay = v;
    else if (k == "margin") c.margin = v;
    else if (k == "margin_rel") c.margin_rel = v;
    else if (k == "sparse") c.sparse = v;
    else if (k == "min_weight") c.min_weight = v;
    else if (k == "confidence") c.confidence = v;
    else if (k == "probe_frames") c.probe_frames = (int) v;
    else if (k == "settle") c.settle = (int) v;
    else if (k == "forget_frames") c.forget_frames = v;
    else if (k == "alarm_keep") c.alarm_keep = v;
    else if (k == "alarm_drop") c.alarm_drop = v;
    else if (k == "promising_share") c.promising_share = v;
    else if (k == "promising_se") c.promising_se = v;
    else if (k == "ucb") c.ucb = v;
    else if (k == "skip_empty") c.skip_empty = v != 0;
    else {
      std::fprintf(stderr, "auto_replay: unknown setting '%s'\n", argv[i]);
      return 2;
    }
  }
  c.warmup_share = std::max(c.probe_share, c.warmup_share);
  c.early_share = std::max(c.probe_share, c.early_share);
  ue::AutoChooser chooser(c);
  ue::MarkerTrust trust;
  const bool verbose = std::getenv("V") != nullptr;
  int tp = 0, fp = 0, probes = 0;
  std::map<int, int> used;
  std::string timeline, switches;
  for (size_t f = 0; f < frames.size(); f++) {
    const int before = chooser.incumbent();
    const int a = chooser.choose(f);
    const Obs &o = frames[f][a];
    tp += o.tp, fp += o.fp;
    probes += a != chooser.incumbent();
    used[a]++;
    const double reward = trust.score(f, o.ids.data(), (int) o.ids.size());
    chooser.feedback(f, reward);
    if (verbose && (a != chooser.incumbent() || reward > 0 || (f > 0 && frames[f][0].tp > 0)))
      std::printf("  %zu %s%s reward %.1f (true %d; none would: %d) score %+.2f w %.2f\n", f, kShort[a],
                  a != before ? " probe" : "", reward, o.tp, frames[f][0].tp, chooser.score(a), chooser.weight(a));
    if (chooser.incumbent() != before)
      switches += std::to_string(f) + ":" + kShort[before] + ">" + kShort[chooser.incumbent()] + " ";
    if (f % 10 == 9) timeline += std::string(kShort[chooser.incumbent()]) + " ";
  }
  int best_tp = -1, best = -1;
  for (int a = 0; a < ue::kAutoArmCount; a++) {
    if (!((arms >> a) & 1u)) continue;
    int t = 0, e = 0;
    for (auto &fr : frames) t += fr[a].tp, e += fr[a].fp;
    std::printf("%-10s %6d true %4d false\n", ue::auto_arm_name(a), t, e);
    if (t > best_tp) best_tp = t, best = a;
  }
  std::printf("%-10s %6d true %4d false  %.3f of the best (%s), precision %.4f, %d probe frames, %llu switches, ends on %s\n",
              "auto", tp, fp, best_tp > 0 ? (double) tp / best_tp : 0.0, ue::auto_arm_name(best),
              tp + fp ? (double) tp / (tp + fp) : 0.0, probes, (unsigned long long) chooser.switches(),
              ue::auto_arm_name(chooser.incumbent()));
  std::printf("switches: %s\nincumbent every 10 frames: %s\n", switches.c_str(), timeline.c_str());
  return 0;
}
