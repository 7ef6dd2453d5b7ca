// Cyclone DDS 0.10 (C API) backend of the bus.
#include <dds/dds.h>

#include <cstdlib>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include "binpick/bus/bus.hpp"
#include "binpick/bus/ports.hpp"
#include "binpick/log/log.hpp"
#include "binpick/process/memory.hpp"
#include "convert.hpp"
#include "system_limits.hpp"

namespace binpick::bus {
namespace detail {

struct TypeSupport {
  const dds_topic_descriptor_t* descriptor;
  std::size_t c_size;
  void (*to_vendor)(const void* domain, void* c, cyc::Arena& arena);
  void (*from_vendor)(const void* c, void* domain);
};

namespace {

template <class D, class C>
const TypeSupport& make_type_support(const dds_topic_descriptor_t* descriptor) {
  static const TypeSupport support{
      descriptor, sizeof(C),
      [](const void* d, void* c, cyc::Arena& arena) {
        cyc::to_c(*static_cast<const D*>(d), *static_cast<C*>(c), arena);
      },
      [](const void* c, void* d) { cyc::from_c(*static_cast<const C*>(c), *static_cast<D*>(d)); }};
  return support;
}

std::string error_text(dds_return_t rc) { return dds_strretcode(rc); }

dds_duration_t to_duration(std::chrono::nanoseconds ns) {
  return ns.count() <= 0 ? DDS_INFINITY : static_cast<dds_duration_t>(ns.count());
}

// Owns a dds_qos_t built from a profile; every policy is set explicitly.
class Qos {
 public:
  explicit Qos(const QosProfile& p, bool writer) : qos_(dds_create_qos()) {
    dds_qset_reliability(qos_,
                         p.reliability == Reliability::reliable ? DDS_RELIABILITY_RELIABLE
                                                                : DDS_RELIABILITY_BEST_EFFORT,
                         DDS_SECS(1));
    dds_qset_history(qos_,
                     p.history == History::keep_last ? DDS_HISTORY_KEEP_LAST : DDS_HISTORY_KEEP_ALL,
                     p.depth);
    dds_qset_durability(qos_, p.durability == Durability::volatile_
                                  ? DDS_DURABILITY_VOLATILE
                                  : DDS_DURABILITY_TRANSIENT_LOCAL);
    dds_qset_deadline(qos_, to_duration(p.deadline));
    dds_qset_liveliness(qos_, DDS_LIVELINESS_AUTOMATIC, to_duration(p.liveliness_lease));
    dds_qset_ownership(
        qos_, p.ownership == Ownership::shared ? DDS_OWNERSHIP_SHARED : DDS_OWNERSHIP_EXCLUSIVE);
    if (writer) dds_qset_ownership_strength(qos_, p.ownership_strength);
    // As Fast DDS's (backend.cpp there); keep-last is unlimited, as Cyclone's default.
    if (p.history == History::keep_all) dds_qset_resource_limits(qos_, 5000, 10, 500);
    // Plain XCDR1 only: what Fast DDS 2.9 speaks for @final types.
    const dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
    dds_qset_data_representation(qos_, 1, &xcdr1);
  }
  ~Qos() { dds_delete_qos(qos_); }
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  const dds_qos_t* get() const { return qos_; }

 private:
  dds_qos_t* qos_;
};

std::string domain_xml(const TransportSettings& t) {
  std::ostringstream x;
  x << "<CycloneDDS><Domain id=\"any\"><General>";
  if (!t.interfaces.empty()) {
    x << "<Interfaces>";
    for (const auto& a : t.interfaces) x << "<NetworkInterface address=\"" << a << "\"/>";
    x << "</Interfaces>";
  }
  x << "<AllowMulticast>" << (t.peers.empty() ? "default" : "false") << "</AllowMulticast>"
    << "<MaxMessageSize>" << t.max_message_bytes << "B</MaxMessageSize>"
    << "<FragmentSize>" << t.fragment_bytes << "B</FragmentSize>"
    << "</General><Discovery>";
  if (!t.peers.empty()) {
    // A fixed participant index puts us on the well-known unicast ports that peers probe.
    x << "<ParticipantIndex>auto</ParticipantIndex>"
      << "<MaxAutoParticipantIndex>" << t.max_participants_per_host - 1
      << "</MaxAutoParticipantIndex><Peers>";
    for (const auto& p : t.peers) x << "<Peer address=\"" << p << "\"/>";
    x << "</Peers>";
  }
  const auto rcvbuf = usable_socket_buffer(t.socket_buffer_bytes, "Cyclone DDS");
  // A `min` above net.core.rmem_max makes participant creation fail, `max` only warns:
  // ask for the (possibly reduced) size as both.
  x << "</Discovery><Internal><SocketReceiveBufferSize min=\"" << rcvbuf << "B\" max=\"" << rcvbuf
    << "B\"/><SocketSendBufferSize min=\"64KiB\" max=\"" << t.socket_buffer_bytes
    << "B\"/><Watermarks><WhcHigh>" << t.writer_high_watermark_bytes
    << "B</WhcHigh></Watermarks></Internal>";
  // Protocol trace for diagnosing interop: BINPICK_CYCLONE_TRACE=<file>.
  if (const char* trace = std::getenv("BINPICK_CYCLONE_TRACE")) {
    x << "<Tracing><Verbosity>finest</Verbosity><OutputFile>" << trace << "</OutputFile></Tracing>";
  }
  x << "</Domain></CycloneDDS>";
  return x.str();
}

// Cyclone configures a domain once per process; participants on it share that config.
class Domains {
 public:
  static Domains& instance() {
    static Domains d;
    return d;
  }
  void acquire(int domain_id, const TransportSettings& t) {
    const std::lock_guard lock(mutex_);
    auto& entry = domains_[domain_id];
    if (entry.users++ > 0) return;
    warn_if_ports_ephemeral(domain_id, t.max_participants_per_host);
    const auto xml = domain_xml(t);
    entry.handle = dds_create_domain(static_cast<dds_domainid_t>(domain_id), xml.c_str());
    if (entry.handle < 0) {
      const auto rc = entry.handle;
      domains_.erase(domain_id);
      throw std::runtime_error("Cyclone DDS: cannot create domain " + std::to_string(domain_id) +
                               ": " + error_text(rc));
    }
  }
  void release(int domain_id) {
    const std::lock_guard lock(mutex_);
    auto it = domains_.find(domain_id);
    if (it == domains_.end() || --it->second.users > 0) return;
    dds_delete(it->second.handle);
    domains_.erase(it);
  }

 private:
  struct Entry {
    dds_entity_t handle = 0;
    int users = 0;
  };
  std::mutex mutex_;
  std::map<int, Entry> domains_;
};

}  // namespace

class ParticipantImpl {
 public:
  explicit ParticipantImpl(const ParticipantOptions& options) : domain_id_(options.domain_id) {
    Domains::instance().acquire(domain_id_, options.qos.transport);
    participant_ =
        dds_create_participant(static_cast<dds_domainid_t>(domain_id_), nullptr, nullptr);
    if (participant_ < 0) {
      Domains::instance().release(domain_id_);
      throw std::runtime_error("Cyclone DDS: cannot create a participant on domain " +
                               std::to_string(domain_id_) + ": " + error_text(participant_));
    }
    // The partition is a publisher's and subscriber's: writers and readers hang below them.
    dds_qos_t* qos = dds_create_qos();
    const std::string& partition = options.qos.transport.partition;
    if (!partition.empty()) dds_qset_partition1(qos, partition.c_str());
    publisher_ = dds_create_publisher(participant_, qos, nullptr);
    subscriber_ = dds_create_subscriber(participant_, qos, nullptr);
    dds_delete_qos(qos);
    if (publisher_ < 0 || subscriber_ < 0) {
      dds_delete(participant_);
      Domains::instance().release(domain_id_);
      throw std::runtime_error("Cyclone DDS: cannot create publisher/subscriber");
    }
  }
  ~ParticipantImpl() {
    dds_delete(participant_);
    Domains::instance().release(domain_id_);
  }

  dds_entity_t topic(const std::string& name, const TypeSupport& type) {
    const std::lock_guard lock(mutex_);
    if (auto it = topics_.find(name); it != topics_.end()) {
      if (it->second.first != &type) {
        throw std::invalid_argument("topic '" + name + "' already used with another type");
      }
      return it->second.second;
    }
    const auto topic =
        dds_create_topic(participant_, type.descriptor, name.c_str(), nullptr, nullptr);
    if (topic < 0) {
      throw std::runtime_error("Cyclone DDS: cannot create topic " + name + ": " +
                               error_text(topic));
    }
    topics_.emplace(name, std::make_pair(&type, topic));
    return topic;
  }
  dds_entity_t participant() const { return participant_; }
  dds_entity_t publisher() const { return publisher_; }
  dds_entity_t subscriber() const { return subscriber_; }

 private:
  int domain_id_;
  dds_entity_t participant_ = 0;
  dds_entity_t publisher_ = 0;
  dds_entity_t subscriber_ = 0;
  std::mutex mutex_;
  std::map<std::string, std::pair<const TypeSupport*, dds_entity_t>> topics_;
};

namespace {

class CycloneWriter final : public WriterImpl {
 public:
  CycloneWriter(ParticipantImpl& p, const std::string& topic, const TypeSupport& type,
                const QosProfile& qos)
      : type_(type), topic_(topic), c_sample_(type.c_size) {
    const Qos q(qos, true);
    writer_ = dds_create_writer(p.publisher(), p.topic(topic, type), q.get(), nullptr);
    if (writer_ < 0) {
      throw std::runtime_error("Cyclone DDS: cannot create a writer on " + topic + ": " +
                               error_text(writer_));
    }
  }
  ~CycloneWriter() override { dds_delete(writer_); }

  bool write(const void* sample) override {
    const std::lock_guard lock(mutex_);
    std::fill(c_sample_.begin(), c_sample_.end(), std::byte{0});
    type_.to_vendor(sample, c_sample_.data(), arena_);
    const auto rc = dds_write(writer_, c_sample_.data());
    arena_.clear();
    if (rc != DDS_RETCODE_OK) {
      LOG_WARN << "Cyclone DDS: write on " << topic_ << " failed: " << error_text(rc);
      return false;
    }
    return true;
  }

  int matched() const override {
    dds_publication_matched_status_t s{};
    dds_get_publication_matched_status(writer_, &s);
    return static_cast<int>(s.current_count);
  }

 private:
  const TypeSupport& type_;
  std::string topic_;
  std::mutex mutex_;
  std::vector<std::byte> c_sample_;
  cyc::Arena arena_;
  dds_entity_t writer_ = 0;
};

class CycloneReader final : public ReaderImpl {
 public:
  CycloneReader(ParticipantImpl& p, const std::string& topic, const TypeSupport& type,
                const QosProfile& qos, ReaderEvents& events)
      : type_(type), events_(events) {
    const Qos q(qos, false);
    dds_listener_t* listener = dds_create_listener(this);
    dds_lset_data_available(listener, &CycloneReader::on_data_available);
    dds_lset_subscription_matched(listener, &CycloneReader::on_matched);
    dds_lset_liveliness_changed(listener, &CycloneReader::on_liveliness);
    dds_lset_requested_deadline_missed(listener, &CycloneReader::on_deadline);
    reader_ = dds_create_reader(p.subscriber(), p.topic(topic, type), q.get(), listener);
    dds_delete_listener(listener);
    if (reader_ < 0) {
      throw std::runtime_error("Cyclone DDS: cannot create a reader on " + topic + ": " +
                               error_text(reader_));
    }
  }
  ~CycloneReader() override {
    dds_set_listener(reader_, nullptr);
    dds_delete(reader_);
  }

  bool take_next(void* out) override {
    for (;;) {
      void* samples[1] = {nullptr};
      dds_sample_info_t info[1];
      const auto n = dds_take(reader_, samples, info, 1, 1);  // loaned sample
      if (n <= 0) return false;
      const bool valid = info[0].valid_data;
      if (valid) type_.from_vendor(samples[0], out);
      dds_return_loan(reader_, samples, n);
      if (valid) return true;
    }
  }

  int matched() const override {
    dds_subscription_matched_status_t s{};
    dds_get_subscription_matched_status(reader_, &s);
    return static_cast<int>(s.current_count);
  }

  LivelinessStatus liveliness() const override {
    dds_liveliness_changed_status_t s{};
    dds_get_liveliness_changed_status(reader_, &s);
    return {static_cast<int>(s.alive_count), static_cast<int>(s.not_alive_count), 0, 0};
  }

 private:
  static void on_data_available(dds_entity_t, void* arg) {
    static_cast<CycloneReader*>(arg)->events_.data_available();
  }
  static void on_matched(dds_entity_t, const dds_subscription_matched_status_t s, void* arg) {
    static_cast<CycloneReader*>(arg)->events_.matched(
        {static_cast<int>(s.current_count), static_cast<int>(s.total_count)});
  }
  static void on_liveliness(dds_entity_t, const dds_liveliness_changed_status_t s, void* arg) {
    static_cast<CycloneReader*>(arg)->events_.liveliness(
        {static_cast<int>(s.alive_count), static_cast<int>(s.not_alive_count),
         static_cast<int>(s.alive_count_change), static_cast<int>(s.not_alive_count_change)});
  }
  static void on_deadline(dds_entity_t, const dds_requested_deadline_missed_status_t s, void* arg) {
    static_cast<CycloneReader*>(arg)->events_.deadline_missed(static_cast<int>(s.total_count));
  }

  const TypeSupport& type_;
  ReaderEvents& events_;
  dds_entity_t reader_ = 0;
};

}  // namespace

std::unique_ptr<WriterImpl> make_writer(ParticipantImpl& participant, const std::string& topic,
                                        const TypeSupport& type, const QosProfile& qos) {
  return std::make_unique<CycloneWriter>(participant, topic, type, qos);
}

std::unique_ptr<ReaderImpl> make_reader(ParticipantImpl& participant, const std::string& topic,
                                        const TypeSupport& type, const QosProfile& qos,
                                        ReaderEvents& events) {
  return std::make_unique<CycloneReader>(participant, topic, type, qos, events);
}

#define BINPICK_CYC_SUPPORT_IN(DomainNs, CName, Name)               \
  template <>                                                       \
  const TypeSupport& type_support<DomainNs::Name>() {               \
    return make_type_support<DomainNs::Name, CName>(&CName##_desc); \
  }
#define BINPICK_CYC_SUPPORT(Name) BINPICK_CYC_SUPPORT_IN(msg, binpick_##Name, Name)
BINPICK_TOPIC_TYPES(BINPICK_CYC_SUPPORT)
BINPICK_CYC_SUPPORT_IN(msg::sim, binpick_sim_World, World)

}  // namespace detail

Participant::Participant(const ParticipantOptions& options)
    : qos_((process::keep_large_allocations_warm(), options.qos)),
      domain_id_(options.domain_id),
      impl_(std::make_unique<detail::ParticipantImpl>(options)) {}
Participant::~Participant() = default;
const char* Participant::vendor() { return "cyclonedds"; }

}  // namespace binpick::bus
