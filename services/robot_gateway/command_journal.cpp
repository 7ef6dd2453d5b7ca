#include "command_journal.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "binpick/protocol/messages.hpp"

namespace binpick::gateway {
namespace {

std::string line(const JournalEntry& e) {
  return std::to_string(e.request_id) + " " + std::to_string(e.first_id) + " " +
         std::to_string(e.count) + " " + std::to_string(e.boot) + "\n";
}

void write_durably(const std::string& path, const std::string& text, int flags) {
  const int fd = open(path.c_str(), flags | O_WRONLY | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  const bool ok =
      write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) && fsync(fd) == 0;
  const int error = errno;
  close(fd);
  if (!ok) throw std::runtime_error("cannot write " + path + ": " + std::strerror(error));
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
  if (!path_.empty()) write_durably(path_, line(entry), O_CREAT | O_APPEND);
}

void CommandJournal::rewrite() {
  appended_ = 0;
  if (path_.empty()) return;
  std::string text;
  for (const auto& e : entries_) text += line(e);
  // Through a temporary file and rename, so that a crash leaves the old or the new journal.
  const auto temporary = path_ + ".new";
  write_durably(temporary, text, O_CREAT | O_TRUNC);
  if (std::rename(temporary.c_str(), path_.c_str()) != 0) {
    throw std::runtime_error("cannot replace " + path_ + ": " + std::strerror(errno));
  }
}

}  // namespace binpick::gateway
