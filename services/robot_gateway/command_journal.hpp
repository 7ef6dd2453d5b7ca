// Command ids that survive gateway restarts (PROTOCOL.md, section 6): before the first protocol
// command of a RobotCommand is sent, the request id, the ids it uses and the controller's boot
// id are appended to a file and fsync'd. A restarted gateway that gets the same request again
// sends the same ids, and the controller answers with the first results instead of moving
// again. Ids strictly increase across restarts.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <string>

namespace binpick::gateway {

struct JournalEntry {
  std::uint64_t request_id = 0;
  std::uint32_t first_id = 0;
  std::uint32_t count = 0;
  std::uint32_t boot = 0;  // controller boot the ids were sent to
};

class CommandJournal {
 public:
  // Reads `path` if it exists (a torn last line from a crash is ignored); an empty path keeps
  // the journal in memory only. Throws std::runtime_error if the file cannot be written.
  explicit CommandJournal(std::string path, std::size_t keep = 256);

  std::optional<JournalEntry> find(std::uint64_t request_id) const;
  // Reserves `count` ids for `request_id`, above every id used so far and above `floor`
  // (the controller's last finished id), and makes it durable before returning.
  JournalEntry record(std::uint64_t request_id, std::uint32_t count, std::uint32_t boot,
                      std::uint32_t floor);
  std::uint32_t next_id() const { return next_id_; }

 private:
  void append(const JournalEntry& entry);
  void rewrite();

  std::string path_;
  std::size_t keep_;
  std::deque<JournalEntry> entries_;  // oldest first
  std::uint32_t next_id_ = 1;
  std::size_t appended_ = 0;  // lines in the file beyond `keep_`, before it is rewritten
};

}  // namespace binpick::gateway
