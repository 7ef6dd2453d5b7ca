// binpick: the cell's tool. Verbs arrive with their issues; this build has:
//   binpick bench transport [--samples N] [--sizes B,B,...] [--domain D] [--qos FILE] [--json FILE]
//   binpick sim render [--part NAME] [--parts N] [--seed S] [--pose overview|JSON] --out DIR ...
//   binpick bench detector [--scenes N] [--seed S] [--threads T] [--json FILE] ...
//   binpick register pattern --image F --roi x,y,w,h [--mask F] --out MODEL [--name N] ...
//   binpick match --model MODEL[,MODEL...] --image F [--json FILE] [--draw FILE.png] ...
//   binpick calibrate camera|stereo|hand-eye ... --board COLSxROWS --square MM --out FILE.yaml
//   binpick cell prepare [--config cell.yaml] [--data DIR] [--parts NAME,...] ...
//   binpick cell start|pause|resume|stop|ack [--cell FILE] [--domain D]
//   binpick cell run [--config cell.yaml] [--data DIR] [--parts N] [--json FILE] ...
//   binpick health <service> [--domain D] [--timeout S] ...
//   binpick eval accuracy [--part NAME] [--method best|paper3] [--quick] [--json FILE] ...
//   binpick eval bins [--part NAME] [--bins K] [--parts N] [--seed S] [--json FILE] ...
//   binpick eval chaos [--kills K] [--seed S] [--parts N] [--json FILE] ...
#include <algorithm>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "bench_detector.hpp"
#include "bench_transport.hpp"
#include "binpick/bus/bus.hpp"
#include "binpick/config/args.hpp"
#include "binpick/config/config.hpp"
#include "binpick/log/log.hpp"
#include "calibrate_verbs.hpp"
#include "cell_control_verbs.hpp"
#include "cell_prepare.hpp"
#include "cell_run.hpp"
#include "eval_accuracy.hpp"
#include "eval_bins.hpp"
#include "eval_chaos.hpp"
#include "health_verb.hpp"
#include "pattern_verbs.hpp"
#include "sim_render.hpp"

namespace {

constexpr const char* usage = R"(usage: binpick <verb> [options]

verbs:
  bench transport   round-trip latency of 1 KB, 614,400 B and 4,608,000 B StereoFrame
                    samples for every pairing of the built DDS flavours (fastdds, cyclonedds),
                    with the shipped QoS; the other flavour's binpick is found under build/

  bench detector    the pattern matcher (gpm) against OpenCV's GeneralizedHoughGuil and a
                    rotated matchTemplate bank on seeded bin scenes of the reference cell
                    (wheel hub, brake disc, connecting rod): recall, precision, position and
                    angle RMS, median ms per image; gpm as the detector searches piles
                    (scale, polarity ignored), and so with each part also taught tilted
                    (views, multiple pattern registration); gpm's precision on the planar set

  sim render        a seeded pile of parts in the cell's bin, rendered by the simulated
                    stereo camera: left.png, right.png, depth_left.png, ids_left.png and
                    truth.json (poses, cameras, feature visibility, timings) in --out DIR

  register pattern  trains a shape model (edge points and directions on pyramid levels) on
                    a region of an image and saves it as a versioned model file

  calibrate camera  one camera's intrinsics and distortion from chessboard images
  calibrate stereo  both cameras and their extrinsics from chessboard image pairs
  calibrate hand-eye  the camera's pose in the flange from chessboard images and the
                    robot's flange poses (AX = XB, then reprojection-error refinement)

  cell prepare      the preparatory stage in the simulated cell, with the robot and the
                    camera as a user has them: starts binpick-sim, the robot gateway and the
                    camera; calibration stations over a chessboard, stereo and hand-eye
                    calibration; then per part the reference part alone in the bin: the
                    camera's exposure on it, its overview and fine models, reference pose
                    and taught grasps, and, for a part whose file declares bottom-face
                    features (the hub, the brake disc), the part turned over: models of
                    that face, which the piles show as often, and tipped over onto its rim
                    (as parts lean on a wall or a neighbour), once lying so and once propped
                    steeper: overview models of that face leaning, its pose measured in a
                    view along its normal; and a rod stood on its edge (as rods stand in a
                    pile, no face showing): overview models of it so, its pose measured from
                    the fine pair's edges; writes them to the cell data folder (never reads
                    the simulation's truth)

  cell run          the whole cell, every service its own supervised process (and binpick-sim
                    when the cell's controller is the sim): empties the bin, prints a line
                    per pick (score, pose error against the sim's truth, grasp, compute
                    times) and a summary, then stops everything

  cell start|pause|resume|stop|ack  the operator's control of a running cell's
                    sequencer: start a run, pause after the current motion, resume, stop
                    cleanly, acknowledge a fault stop (nothing moves until then)

  health <service>  is a service of the cell alive (its Heartbeat arrives) and ready (its
                    ServiceStatus says READY)? exit 0 or 1: the compose healthcheck

  eval accuracy     the paper's Tables 1 and 2 (§7.1) on the simulated cell: the camera moved
                    from the reference flange pose every 5 mm along X, Y, Z (±50 mm) and every
                    1° about X, Y, Z through the reference part (±20°); the motion the fine
                    search sees (eq. 13) against the commanded one (eq. 12): mean, std, max
                    per axis beside the paper's. In-process (no DDS, no services): the views
                    are rendered with the sim's true rig and error model, measured with the
                    data folder's calibration and registration (run cell prepare first)

  eval bins         K fresh seeded bins emptied by the whole cell (cell run, one after the
                    other): per bin and in total the demo's summary, the share of the parts
                    lying pickable that were picked, every pick's pose error (sim's truth)
  eval chaos        a full bin emptied while random services are SIGKILLed at random
                    moments: parts lost, records duplicated, double grasps, collisions, and
                    the recovery time from each restart to the next completed step

  match             finds saved models in an image: one line per match (model, x, y, angle,
                    scale, score, standard errors), the best model per location wins

options of sim render:
  --part NAME       a part of config/parts/ (default wheel_hub) or a .yaml file
  --parts N         parts in the pile (default 20)
  --seed S          pile seed (default 1)
  --pose P          left camera pose: overview (default), or JSON inline or in a file,
                    {"xyz": [x, y, z], "rpy_deg": [rx, ry, rz]} or truth.json's
                    {"position": [...], "orientation": [qx, qy, qz, qw]}; metres, base
                    frame, R = Rz Ry Rx; overview is commanded through the nominal hand-eye,
                    a JSON pose is where the true camera is
  --out DIR         where the images and truth.json go (required)
  --size WxH        render at another size, intrinsics scaled (default: the cell camera's)
  --repeat R        render the pair R times, report the median time (default 1)
  --supersampling K K x K samples a pixel: 1 (none), 2, 4, 6 or 8 (default: the cell's
                    sim.supersampling, 4 in the shipped cell); the time grows with K^2
  --cell FILE       cell configuration (default config/cell.yaml of this installation)
  --json FILE       also write the timings as JSON

options of calibrate camera|stereo|hand-eye (globs are quoted; files pair by sorted name):
  calibrate camera --images 'GLOB' --board COLSxROWS --square MM --out FILE.yaml [--json FILE]
  calibrate stereo --left 'GLOB' --right 'GLOB' --board COLSxROWS --square MM --out FILE.yaml
                   [--json FILE]
  calibrate hand-eye --images 'GLOB' --poses 'GLOB' --intrinsics FILE --board COLSxROWS
                   --square MM --out FILE.yaml [--method park|horaud|tsai|andreff|daniilidis]
                   [--json FILE]
  --board COLSxROWS inner corners of the chessboard, e.g. 9x6 (COLS != ROWS)
  --square MM       square size in millimetres
  --radial N        radial distortion terms fitted, 1-3 (default 1: k1, for narrow lenses)
  --tangential      also fit p1, p2
  --poses 'GLOB'    flange poses in the base frame, ViSP's pose YAML (t in m, theta-u in rad)
  --intrinsics FILE a camera or stereo file of calibrate (a stereo file's left camera), or
                    ViSP's camera XML (.xml)
  --method M        the closed form of AX = XB (default park)

options of cell run (after binpick cell prepare):
  --config FILE     the cell (default config/cell.yaml of this installation); a service's
                    settings file, if any, is <service>.yaml beside it
  --data DIR        the cell data folder (default: the cell file's data_folder); the
                    services' logs go to DIR/logs/<service>.log
  --part NAME       sim: the part of the pile (default wheel_hub)
  --parts N         sim: parts in the pile (default 20)
  --seed S          sim: pile seed (default 1)
  --time-scale X    sim: motions X times faster than real (default 1)
  --flavour S=V,... run service S (sim, robot-gateway, camera, detector, pose-estimator,
                    grasp-planner, sequencer) of DDS flavour V (fastdds or cyclonedds);
                    default: this binary's
  --standby S,...   run detector and/or pose-estimator as a hot-standby pair: a second
                    instance (S-2) answers too, the first reply counts; either may die
  --netns S=NS,...  run service S inside network namespace NS (ip netns exec, as root): a
                    cell spread over hosts, tested on one machine
  --domain D        DDS domain of the cell (default 0)
  --timeout S       stop the run after S seconds (default 3600)
  --log-level L     of the services (default info)
  --json FILE       also write the summary: parts, picked, not_pickable, attempts,
                    failures, collisions, pose_error_mm/deg, stage_ms, cycle_s;
                    not_pickable's not_detected: parts left that no candidate named;
                    picks_lost, picks_duplicated, double_grasps: the sim's parts that
                    left the bin against the ok PickRecords; with faults, "faults"
  --kill S@EVENT,...  SIGKILL service S when the sequencer's CycleEvent EVENT first comes
                    (capture, detect, pose, plan, approach, grasp, lift, place, ...); the
                    supervisor restarts it (fault injection)
  --freeze S@EVENT,...  SIGSTOP service S at EVENT, SIGCONT 5 s later (a peer unreachable)
  --cut-link EVENT,...  cut the gateway's link to binpick-sim at EVENT for 3 s (a relay
                    carries it)
  exit status: 0 the bin finished (empty, or only parts none can pick), 1 a fault, a
  collision or the timeout stopped it, 2 a setup error

options of cell prepare:
  --config FILE     the cell (default config/cell.yaml of this installation); binpick-sim,
                    the robot gateway and the camera read <service>.yaml beside it, if any
                    (sim.yaml, robot-gateway.yaml, camera.yaml)
  --data DIR        the cell data folder to write (default: the cell file's data_folder):
                    calibration/stereo.yaml, hand_eye.yaml, captures/ (every station's pair
                    and flange pose, for binpick calibrate), camera.yaml (the exposure at
                    which no registered part's faces clip, measured at each part's fine
                    view), parts/NAME/registration.yaml and the models it names
  --parts NAME,...  the parts to register, config/parts/NAME.yaml (default wheel_hub)
  --no-parts        calibrate only
  --no-calibration  register only, with the data folder's calibration
  --board COLSxROWS the chessboard binpick-sim lays in the bin (default 11x8)
  --square MM       its square size (default 12)
  --stations N      calibration stations, the first N of 33, 4-33 (default 33: 15 stereo
                    pairs, then 9 views over each camera's image, borders and corners)
  --domain D        DDS domain of the started processes (default 0)
  --time-scale X    binpick-sim's motions X times faster than real (default 20)
  --seed S          binpick-sim's seed: where the target and the part lie, robot errors
                    (default 1)
  --json FILE       also write the figures (calibration, registrations) as JSON
  --log-level L     of this tool and the processes it starts (default warn)

options of eval accuracy (after binpick cell prepare):
  --config FILE     the cell (default config/cell.yaml of this installation)
  --data DIR        the prepared cell data folder (default: the cell file's data_folder)
  --part NAME       the registered part (default wheel_hub)
  --seed S          image noise and robot repeatability draws of the stations (default 1)
  --method M        best (default: least-squares frame of all features refined on their
                    stereo reprojection) or paper3 (the paper's frame of the three features
                    spanning the largest triangle, eq. 9-11, no refinement); both with the
                    ellipses fitted again where the pose predicts them
  --stations RUNS   only these runs, RUN[,RUN...] of X, Y, Z, RX, RY, RZ (default all)
  --quick           4 stations per run (its halves and quarters) instead of 21 or 41
  --json FILE       also write {"table1": {"X": {"mean", "std", "max"}, ...}, "table2",
                    "method", "stations": [each station's error, estimated - commanded,
                    signed]}
  --plot FILE.png   also draw the position and rotation error per station

options of eval bins (after binpick cell prepare):
  --bins K          bins of seeds S, S+1, ..., S+K-1 (default 5)
  --seed S          the first bin's seed (default 1)
  --part NAME, --parts N, --time-scale X, --config, --data, --flavour, --domain, --timeout
                    (per bin), --log-level: as cell run's
  --json FILE       also write the totals as cell run's summary plus "pickable",
                    "picked_of_pickable", "compute_ms" (detect + pose + grasp per pick),
                    "bins" (one line each) and "picks" (every pick with its pose error); each
                    bin's own summary is in DATA/eval/bins-PART-seedS.json, the frames
                    and results of its failed attempts in DATA/eval/failures-PART-seedS/
  --plot FILE.png   also draw the parts picked over time, per bin
  exit status: 0 every bin finished without a collision, 1 else, 2 a setup error

options of eval chaos (after binpick cell prepare):
  --kills K         random SIGKILLs (default 50), each of the camera, detector, pose
                    estimator, grasp planner, sequencer or robot gateway, drawn with seed S;
                    the next comes 0.2-2 s after the cell recovered from the last
  --seed S          the pile's and the kills' seed (default 1)
  --part NAME, --parts N, --time-scale X, --config, --data, --flavour, --domain, --timeout,
                    --log-level: as cell run's
  --json FILE       also write {"kills", "parts", "picked", "left_in_bin", "picks_lost",
                    "picks_duplicated", "double_grasps", "collisions", "recovery_s":
                    {"median", "max"}, "unrecovered", "outcome", "detail", "injected"}; the
                    run's own summary is in DATA/eval/chaos-PART-seedS-killsK.json
  exit status: 0 every part picked, nothing lost or duplicated, no double grasp, no
  collision; 1 else; 2 a setup error

options of register pattern:
  --image F         the training image (read as 8-bit grey; required)
  --roi x,y,w,h     the region of the part in the image (required)
  --mask F          a grey image of the image's size: pixels that are 0 are left out
  --out MODEL       the model file to write: .yml, .yml.gz or .json (required)
  --name N          the model's name (default: MODEL's file name without extensions)
  --levels L        pyramid levels, 1-6 (default: automatic from the region's size)
  --contrast C      edge threshold in grey levels per pixel (default: from the region)

options of match:
  --model MODEL[,MODEL...]  model files to search for (required)
  --image F         the image to search (read as 8-bit grey; required)
  --min-score S     minimum mean direction agreement, (0, 1] (default 0.7)
  --angle start,extent  angle range in degrees (default -180,360: the full circle)
  --scale min,max   scale range (default 1,1)
  --polarity use|ignore  ignore: contrast inversion still matches (default use)
  --max-tilt D      also match the model's plane tilted up to D degrees (an affine fit;
                    default 0: rigid)
  --max-overlap O   a match with more of its edge points on a better match's edges is
                    dropped as a second match on one part, 0-1 (default 0.5)
  --num N           report at most N matches, the best first (default 0: all)
  --roi x,y,w,h     only matches whose origin lies in this region
  --json FILE       also write the matches as JSON
  --draw FILE.png   also write the image with the matches drawn

options of bench detector:
  --scenes N        bin scenes, seeds S, S+1, ... (default 30; the part cycles with the seed)
  --seed S          first scene seed (default 1)
  --threads T       threads of the matcher and of OpenCV (default 1)
  --guil-scenes K   run GeneralizedHoughGuil on the first K scenes (default 3, -1: all;
                    11-42 s per image were measured here)
  --template-scenes K  run the matchTemplate bank on the first K scenes (default 9, -1: all)
  --planar N        planar faces per part (default 10)
  --min-score X     gpm's minimum score (default 0.5)
  --max-tilt D      gpm searches planes tilted up to D degrees (default 0: rigid)
  --polarity P      gpm's polarity: use or ignore (default use)
  --template-threshold X  matchTemplate's minimum TM_CCOEFF_NORMED peak (default 0.5)
  --save DIR        write each scene and its truth and gpm matches drawn
  --cell FILE       cell configuration (default config/cell.yaml of this installation)
  --json FILE       also write the figures as JSON

options of bench transport:
  --samples N       round trips per size and pairing (default 200)
  --sizes B,B,...   sample sizes in bytes (default 1024,614400,4608000)
  --domain D        DDS domain id (default 231)
  --qos FILE        QoS file (default: config/qos.yaml of this tree, or $BINPICK_QOS_FILE)
  --json FILE       also write the figures as JSON
  --log-level L     debug, info, warn or error (default warn)

common:
  --help            this text
  --version         the version
)";

using binpick::config::ArgReader;

[[noreturn]] void usage_error(const std::string& problem) {
  binpick::config::usage_error("binpick", problem);
}

void set_log_level(ArgReader& args) {
  const auto level = binpick::log::parse_level(args.value());
  if (!level) args.fail("--log-level: expected debug, info, warn or error");
  binpick::log::set_level(*level);
}

int bench_transport(ArgReader args) {
  binpick::cli::TransportBenchOptions o;
  std::string role;
  while (args.next()) {
    if (args.is("--samples")) {
      o.samples = static_cast<int>(args.integer(1, 1000000));
    } else if (args.is("--sizes")) {
      o.sizes_bytes.clear();
      std::stringstream s(args.value());
      std::string item;
      while (std::getline(s, item, ',')) {
        o.sizes_bytes.push_back(static_cast<std::uint32_t>(args.integer(item, 2, 64 << 20)));
      }
    } else if (args.is("--domain")) {
      o.domain_id = static_cast<int>(args.integer(0, 232));
    } else if (args.is("--qos")) {
      o.qos_path = args.value();
    } else if (args.is("--json")) {
      o.json_path = args.value();
    } else if (args.is("--log-level")) {
      set_log_level(args);
    } else if (args.is("--role")) {
      role = args.value();
    } else {
      args.unknown();
    }
  }
  if (role == "echo") return binpick::cli::run_transport_echo(o);
  if (role == "ping") return binpick::cli::run_transport_ping(o);
  if (!role.empty()) usage_error("--role: expected echo or ping");
  return binpick::cli::run_transport_bench(o);
}

int bench_detector(ArgReader args) {
  binpick::cli::DetectorBenchOptions o;
  while (args.next()) {
    if (args.is("--scenes")) {
      o.scenes = static_cast<int>(args.integer(1, 10000));
    } else if (args.is("--seed")) {
      o.seed = static_cast<std::uint64_t>(args.integer(0, std::int64_t{1} << 40));
    } else if (args.is("--threads")) {
      o.threads = static_cast<int>(args.integer(1, 256));
    } else if (args.is("--guil-scenes")) {
      o.guil_scenes = static_cast<int>(args.integer(-1, 10000));
    } else if (args.is("--template-scenes")) {
      o.template_scenes = static_cast<int>(args.integer(-1, 10000));
    } else if (args.is("--planar")) {
      o.planar_per_part = static_cast<int>(args.integer(0, 10000));
    } else if (args.is("--min-score")) {
      o.min_score = args.number(0.01, 1);
    } else if (args.is("--max-tilt")) {
      o.max_tilt_deg = args.number(0, 60);
    } else if (args.is("--polarity")) {
      const auto& v = args.value();
      if (v != "use" && v != "ignore") args.fail("--polarity: expected use or ignore");
      o.ignore_polarity = v == "ignore";
    } else if (args.is("--template-threshold")) {
      o.template_threshold = args.number(-1, 1);
    } else if (args.is("--save")) {
      o.save_dir = args.value();
    } else if (args.is("--cell")) {
      o.cell_path = args.value();
    } else if (args.is("--json")) {
      o.json_path = args.value();
    } else if (args.is("--log-level")) {
      set_log_level(args);
    } else {
      args.unknown();
    }
  }
  return binpick::cli::run_detector_bench(o);
}

int sim_render(ArgReader args) {
  binpick::cli::SimRenderOptions o;
  while (args.next()) {
    if (args.is("--part")) {
      o.part = args.value();
    } else if (args.is("--parts")) {
      o.parts = static_cast<int>(args.integer(1, 500));
    } else if (args.is("--seed")) {
      o.seed = static_cast<std::uint64_t>(args.integer(0, std::int64_t{1} << 40));
    } else if (args.is("--pose")) {
      o.pose = args.value();
    } else if (args.is("--out")) {
      o.out_dir = args.value();
    } else if (args.is("--json")) {
      o.json_path = args.value();
    } else if (args.is("--cell")) {
      o.cell_path = args.value();
    } else if (args.is("--repeat")) {
      o.repeat = static_cast<int>(args.integer(1, 1000));
    } else if (args.is("--supersampling")) {
      o.supersampling = static_cast<int>(args.integer(1, 8));
      if (o.supersampling != 1 && o.supersampling % 2 != 0) {
        args.fail("--supersampling: expected 1, 2, 4, 6 or 8, got " +
                  std::to_string(o.supersampling));
      }
    } else if (args.is("--size")) {
      const auto& v = args.value();
      const auto x = v.find('x');
      if (x == std::string::npos) args.fail("--size: expected WxH, got '" + v + "'");
      o.width = static_cast<int>(args.integer(v.substr(0, x), 16, 8192));
      o.height = static_cast<int>(args.integer(v.substr(x + 1), 16, 8192));
    } else if (args.is("--log-level")) {
      set_log_level(args);
    } else {
      args.unknown();
    }
  }
  if (o.out_dir.empty()) usage_error("sim render: --out DIR is required");
  return binpick::cli::run_sim_render(o);
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  // `binpick <verb> --help` too: the usage holds every verb's options.
  const bool help = std::any_of(args.begin(), args.end(),
                                [](const std::string& a) { return a == "--help" || a == "-h"; });
  if (args.empty() || help || args[0] == "help") {
    std::cout << usage << "\n"
              << binpick::cli::cell_control_usage << "\n"
              << binpick::cli::health_usage;
    return args.empty() ? 2 : 0;
  }
  if (args[0] == "--version") {
    std::cout << "binpick " << BINPICK_VERSION << " (" << binpick::bus::Participant::vendor()
              << ")\n";
    return 0;
  }
  binpick::log::init("binpick", "", binpick::log::Level::warn);
  try {
    if (args.size() >= 2 && args[0] == "bench" && args[1] == "detector") {
      return bench_detector(ArgReader("binpick", {args.begin() + 2, args.end()}));
    }
    if (args.size() >= 2 && args[0] == "bench" && args[1] == "transport") {
      return bench_transport(ArgReader("binpick", {args.begin() + 2, args.end()}));
    }
    if (args.size() >= 2 && args[0] == "sim" && args[1] == "render") {
      return sim_render(ArgReader("binpick", {args.begin() + 2, args.end()}));
    }
    if (args.size() >= 2 && args[0] == "register" && args[1] == "pattern") {
      return binpick::cli::register_pattern(ArgReader("binpick", {args.begin() + 2, args.end()}));
    }
    if (args.size() >= 2 && args[0] == "calibrate") {
      const ArgReader rest("binpick", {args.begin() + 2, args.end()});
      if (args[1] == "camera") return binpick::cli::calibrate_camera(rest);
      if (args[1] == "stereo") return binpick::cli::calibrate_stereo(rest);
      if (args[1] == "hand-eye") return binpick::cli::calibrate_hand_eye(rest);
    }
    if (args.size() >= 2 && args[0] == "cell") {
      const ArgReader rest("binpick", {args.begin() + 2, args.end()});
      if (args[1] == "prepare") return binpick::cli::cell_prepare(rest);
      if (args[1] == "run") return binpick::cli::cell_run(rest);
      if (binpick::cli::is_cell_control_verb(args[1])) {
        return binpick::cli::cell_control(args[1], rest);
      }
    }
    if (args.size() >= 2 && args[0] == "eval" && args[1] == "accuracy") {
      return binpick::cli::eval_accuracy(ArgReader("binpick", {args.begin() + 2, args.end()}));
    }
    if (args.size() >= 2 && args[0] == "eval" && args[1] == "bins") {
      return binpick::cli::eval_bins(ArgReader("binpick", {args.begin() + 2, args.end()}));
    }
    if (args.size() >= 2 && args[0] == "eval" && args[1] == "chaos") {
      return binpick::cli::eval_chaos(ArgReader("binpick", {args.begin() + 2, args.end()}));
    }
    if (args[0] == "health") return binpick::cli::health({args.begin() + 1, args.end()});
    if (args[0] == "match") {
      return binpick::cli::match_patterns(ArgReader("binpick", {args.begin() + 1, args.end()}));
    }
    usage_error("unknown verb '" + args[0] + (args.size() > 1 ? " " + args[1] : "") + "'");
  } catch (const binpick::config::ConfigError& e) {
    std::cerr << e.what() << "\n";
    return binpick::config::exit_config_error;
  } catch (const std::exception& e) {
    std::cerr << "binpick: " << e.what() << "\n";
    return 1;
  }
}
