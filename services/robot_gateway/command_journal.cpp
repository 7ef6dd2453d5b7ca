#include "command_journal.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "binpick/process/durable_file.hpp"
#include "binpick/protocol/messages.hpp"

namespace binpick::gateway {
namespace {

std::string line(const JournalEntry& e) {
  return std::to_string(e.request_id) + " " + std::to_string(e.first_id) + " " +
         std::to_string(e.count) + " " + std::to_string(e.boot) + "\n";
}

}  // namespace

CommandJournal::CommandJournal(std::string path, std::size_t keep)
    : path_(std::move(path)), keep_(keep) {
  if (path_.empty()) return;
  std::ifstream in(path_);
  std::string text;
  while (std::getline(in, text)) {
    std::istringstream s(text);
    JournalEntry e;
    std::string rest;
    // A line without all four fields (or cut short by a crash: no newline) is not a record.
    if (!(s >> e.request_id >> e.first_id >> e.count >> e.boot) || (s >> rest) || in.eof()) {
      continue;
    }
    entries_.push_back(e);
    next_id_ = std::max(next_id_, e.first_id + e.count);
  }
  while (entries_.size() > keep_) entries_.pop_front();
  rewrite();  // compacts, and proves the file is writable before the first command
}

std::optional<JournalEntry> CommandJournal::find(std::uint64_t request_id) const {
  // Newest first: a request id is recorded once, but a journal written by hand may repeat one.
  for (auto it = entries_.rbegin(); it != entries_.rend(); ++it) {
    if (it->request_id == request_id) return *it;
  }
  return std::nullopt;
}

JournalEntry CommandJournal::record(std::uint64_t request_id, std::uint32_t count,
                                    std::uint32_t boot, std::uint32_t floor) {
  JournalEntry e{request_id, std::max(next_id_, floor + 1), count, boot};
  // Ids must fit the protocol (1 .. kMaxId); a journal that ran out starts over low, which a
  // controller with a long memory answers with ID_REUSED rather than a motion.
  if (e.first_id + static_cast<std::uint64_t>(count) > protocol::kMaxId) e.first_id = 1;
  append(e);
  entries_.push_back(e);
  next_id_ = e.first_id + count;
  if (entries_.size() > keep_) entries_.pop_front();
  if (++appended_ > keep_) rewrite();
  return e;
}

void CommandJournal::append(const JournalEntry& entry) {
  if (!path_.empty()) process::append_durably(path_, line(entry));
}

void CommandJournal::rewrite() {
  appended_ = 0;
  if (path_.empty()) return;
  std::string text;
  for (const auto& e : entries_) text += line(e);
  process::replace_durably(path_, text);
}

}  // namespace binpick::gateway
