// A run's recording (DIR/run.mcap, run_recording.h) read back for playing it again: the config, every period's
// robot states, phase and object, the phase transitions and the verdict, decoded and checked before anything is
// played, so that a bad file is refused whole rather than half-played.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "caging/recording.pb.h"

namespace caging {

// The recording is not one this program can play: a message of a schema it does not know, a period that lacks
// one of its three messages, no /config. The message names the file and what is wrong.
class RecordingError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One control period: its three messages, all at log_time_ns.
struct RecordedPeriod {
  std::uint64_t log_time_ns = 0;
  recording::RobotStates robots;
  recording::PhaseStatus phase;
  recording::ObjectState object;
};

struct RecordedRun {
  std::string path;
  recording::RunConfig config;
  std::vector<RecordedPeriod> periods;                  // in step order, log times non-decreasing
  std::vector<recording::PhaseTransition> transitions;  // in file order
  std::optional<recording::RunSummary> summary;         // absent from a killed run
  std::uint64_t end_log_time_ns = 0;                    // the mission's end: /summary's time, else after the last period
  bool complete = false;                                // the file was closed properly (McapReader::complete)
  std::uint64_t torn_bytes = 0;                         // a killed writer's partial last write, ignored
  // What was read but is not played, for the user: a topic not in docs/recording.md, a partial last period.
  std::vector<std::string> notes;
};

// Reads and checks `mcap_path`. Throws McapError (not an MCAP file, corrupt) or RecordingError.
//
// Every channel must have a protobuf schema of recording.proto's messages; each topic of docs/recording.md must
// carry its own message type; a topic that the table does not have (a newer writer's) is skipped with a note.
// Each period must have its /robots/state, /phase and /object messages, with the scene's number of robots,
// except the last period of a killed run, which may be cut and is then dropped with a note.
RecordedRun ReadRunRecording(const std::string& mcap_path);

}  // namespace caging
