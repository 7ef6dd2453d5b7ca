// binpick-sequencer: parses its flags, loads its settings file, and runs the strategy of the
// paper's Fig. 15 (strategy.hpp) on the bus until SIGTERM.
#include <string>

#include "binpick/service/service.hpp"
#include "sequencer_node.hpp"
#include "settings.hpp"

namespace {

using namespace binpick;

std::string usage() {
  return std::string(R"(usage: binpick-sequencer [options]

The sequencer: owns the bin-picking strategy (paper §6, Fig. 15) and nothing else. It moves
the robot (RobotCommand) to the overview pose, asks the camera for an overview image
(CaptureRequest) whose Candidates the detector returns, tries them best score first with a fine
search close above each (the pose-estimator's PoseEstimate, the grasp-planner's GraspPlan),
tilts the camera about its X or Y when a pose fails, and executes the plan's approach, grasp,
lift and place. It looks again after every pick, and ends the run when the bin is empty, when
the parts left are none pickable (the reasons counted), on `binpick cell stop`, or on a robot
fault (a collision), after which nothing moves until `binpick cell ack`. An overview without
candidates whose measured surface (Candidates.surface) still stands on the floor is no empty
bin: "parts left, none detected".

Every request has a deadline and is resent with the same id before its failure branch. Every
state of a pick is journaled (fsync'd, <data>/journal/<instance>.jsonl) before it is acted on;
a restart continues an open pick after asking the robot's state and never reuses a pick_id.
Frames and results of failed attempts go to <data>/failures/<pick_id>-<attempt>/. The cell
data folder must hold the calibration (calibration/hand_eye.yaml and stereo.yaml): the views
are commanded through the hand-eye, with the rig's centre above the candidate.

Topics: out RobotCommand, CaptureRequest, CycleEvent, PickRecord (one per pick, keyed by
pick_id; status OK: placed; REJECTED: not pickable, reason starts with the planner's refusal;
FAILED: pose_failed, missed, fault, ...); in RobotState, RobotCommandResult, Candidates,
PoseEstimate, GraspPlan, StereoFrame (own requests only), CellControl. ServiceStatus.detail is
"<waiting|running|paused|stopping|finished|fault>: <what or why>".

)") + sequencer::settings_usage;
}

}  // namespace

int main(int argc, char** argv) {
  const auto text = usage();
  const service::Description description{.program = "binpick-sequencer",
                                         .service = "sequencer",
                                         .version = BINPICK_VERSION,
                                         .usage = text};
  const auto options = service::parse_args(description, {argv + 1, argv + argc});
  const auto settings =
      service::load_or_exit([&] { return sequencer::load_settings(options.config_path); });
  return service::run(description, options, [&](service::Runtime& runtime) {
    return std::make_unique<sequencer::SequencerNode>(runtime, settings, runtime.data());
  });
}
