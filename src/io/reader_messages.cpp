#include "reader_messages.hpp"

#include <assimp/DefaultLogger.hpp>
#include <assimp/LogStream.hpp>
#include <assimp/Logger.hpp>

#include <atomic>
#include <cstddef>
#include <mutex>
#include <string>
#include <vector>

namespace hlbvh::io {

std::string one_line(std::string s) {
  for (char& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

namespace {

/// Where this thread's load collects (null when none runs on it).
thread_local std::vector<std::string>* t_sink = nullptr;

constexpr std::size_t kMaxMessages = 20;

/// Keeps a message for this thread's load; the prefix of assimp's own logger ("Warn,  T0: ")
/// goes.
void collect(const char* message) {
  std::vector<std::string>* sink = t_sink;
  if (sink == nullptr) return;  // another thread's assimp, not a load of ours
  std::string m = one_line(message);
  for (const char* level : {"Warn,", "Error,"})
    if (m.rfind(level, 0) == 0) m.erase(0, std::char_traits<char>::length(level));
  m.erase(0, m.find_first_not_of(' '));
  if (m.size() > 1 && m[0] == 'T') {
    const std::size_t colon = m.find(": ");
    if (colon != std::string::npos && m.find_first_not_of("0123456789", 1) == colon) m.erase(0, colon + 2);
  }
  if (m.empty() || sink->size() >= kMaxMessages) return;
  for (const std::string& seen : *sink)
    if (seen == m) return;
  sink->push_back(m);
}

class ReaderMessageLogger;
std::atomic<const Assimp::Logger*> g_ours{nullptr};         // our logger, while it lives
std::atomic<const Assimp::Logger*> g_attached_to{nullptr};  // the application's logger with our stream

/// The process's logger where the application installed none. Warnings and errors go to the
/// loading thread's collection; every message goes to the streams attached to it, under a lock.
class ReaderMessageLogger final : public Assimp::Logger {
 public:
  ReaderMessageLogger() { g_ours = this; }
  ~ReaderMessageLogger() override {
    const Assimp::Logger* self = this;
    g_ours.compare_exchange_strong(self, nullptr);
    for (const Entry& e : streams_) delete e.stream;  // attached streams are the logger's
  }
  ReaderMessageLogger(const ReaderMessageLogger&) = delete;
  ReaderMessageLogger& operator=(const ReaderMessageLogger&) = delete;

  bool attachStream(Assimp::LogStream* stream, unsigned severity) override {
    if (stream == nullptr) return false;
    if (severity == 0) severity = Debugging | Info | Warn | Err;
    const std::lock_guard<std::mutex> lock(mutex_);
    for (Entry& e : streams_) {
      if (e.stream == stream) {
        e.severity |= severity;
        return true;
      }
    }
    streams_.push_back({stream, severity});
    return true;
  }
  bool detachStream(Assimp::LogStream* stream, unsigned severity) override {
    const std::lock_guard<std::mutex> lock(mutex_);
    for (auto it = streams_.begin(); it != streams_.end(); ++it) {
      if (it->stream != stream) continue;
      it->severity &= ~severity;
      if (it->severity == 0) streams_.erase(it);  // the caller owns it again
      return true;
    }
    return false;
  }

 protected:
  void OnDebug(const char* m) override { forward(Debugging, "Debug, ", m); }
  void OnVerboseDebug(const char* m) override { forward(Debugging, "Debug, ", m); }
  void OnInfo(const char* m) override { forward(Info, "Info,  ", m); }
  void OnWarn(const char* m) override {
    collect(m);
    forward(Warn, "Warn,  ", m);
  }
  void OnError(const char* m) override {
    collect(m);
    forward(Err, "Error, ", m);
  }

 private:
  struct Entry {
    Assimp::LogStream* stream;
    unsigned severity;
  };
  void forward(unsigned level, const char* prefix, const char* m) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (streams_.empty()) return;
    const std::string line = std::string(prefix) + m + "\n";
    for (const Entry& e : streams_)
      if ((e.severity & level) != 0) e.stream->write(line.c_str());
  }
  std::mutex mutex_;
  std::vector<Entry> streams_;
};

/// Our stream on an application's logger, which owns it (and deletes it with itself).
class ReaderMessageStream final : public Assimp::LogStream {
 public:
  explicit ReaderMessageStream(const Assimp::Logger* owner) : owner_(owner) {}
  ~ReaderMessageStream() override {
    const Assimp::Logger* o = owner_;
    g_attached_to.compare_exchange_strong(o, nullptr);
  }
  void write(const char* message) override { collect(message); }

 private:
  const Assimp::Logger* owner_;
};

std::mutex& install_mutex() {
  static std::mutex m;
  return m;
}
std::mutex& application_logger_mutex() {
  static std::mutex m;
  return m;
}

/// Makes sure the process's logger collects; returns whether it is ours.
bool install() {
  const std::lock_guard<std::mutex> lock(install_mutex());
  if (Assimp::DefaultLogger::isNullLogger()) Assimp::DefaultLogger::set(new ReaderMessageLogger);  // assimp owns it
  Assimp::Logger* logger = Assimp::DefaultLogger::get();
  if (logger == g_ours.load()) return true;
  if (logger != g_attached_to.load()) {
    logger->attachStream(new ReaderMessageStream(logger), Assimp::Logger::Warn | Assimp::Logger::Err);
    g_attached_to = logger;
  }
  return false;
}

}  // namespace

ReaderMessages::ReaderMessages(std::vector<std::string>* sink) : serialised_(!install()) {
  if (serialised_) application_logger_mutex().lock();
  t_sink = sink;
}

ReaderMessages::~ReaderMessages() {
  t_sink = nullptr;
  if (serialised_) application_logger_mutex().unlock();
}

}  // namespace hlbvh::io
