// Fast DDS 2.9 backend of the bus.
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <map>
#include <mutex>
#include <stdexcept>

#include "binpick/bus/bus.hpp"
#include "binpick/bus/ports.hpp"
#include "binpick/log/log.hpp"
#include "binpick/process/memory.hpp"
#include "binpickPubSubTypes.h"
#include "convert.hpp"
#include "simPubSubTypes.h"
#include "system_limits.hpp"

namespace fdds = eprosima::fastdds::dds;
namespace frtps = eprosima::fastrtps::rtps;

namespace binpick::bus {
namespace detail {

struct TypeSupport {
  const char* name;
  fdds::TopicDataType* (*make_type)();
  void* (*make_sample)();
  void (*free_sample)(void*);
  void (*to_vendor)(const void* domain, void* vendor);
  void (*from_vendor)(void* vendor, void* domain);  // may take the vendor sample apart
};

namespace {

template <class D, class G, class PubSub>
const TypeSupport& make_type_support(const char* name) {
  static const TypeSupport support{
      name,
      [] { return static_cast<fdds::TopicDataType*>(new PubSub()); },
      [] { return static_cast<void*>(new G()); },
      [](void* p) { delete static_cast<G*>(p); },
      [](const void* d, void* g) { fast::to_fast(*static_cast<const D*>(d), *static_cast<G*>(g)); },
      [](void* g, void* d) { fast::from_fast(*static_cast<G*>(g), *static_cast<D*>(d)); }};
  return support;
}

// A vendor sample owned by a writer or reader, reused so that large frames do not
// allocate on every call.
class Scratch {
 public:
  explicit Scratch(const TypeSupport& type) : type_(type), sample_(type.make_sample()) {}
  ~Scratch() { type_.free_sample(sample_); }
  Scratch(const Scratch&) = delete;
  Scratch& operator=(const Scratch&) = delete;
  void* get() { return sample_; }

 private:
  const TypeSupport& type_;
  void* sample_;
};

eprosima::fastrtps::Duration_t to_duration(std::chrono::nanoseconds ns) {
  if (ns.count() <= 0) return eprosima::fastrtps::c_TimeInfinite;
  return eprosima::fastrtps::Duration_t(static_cast<int32_t>(ns.count() / 1000000000),
                                        static_cast<uint32_t>(ns.count() % 1000000000));
}

template <class Qos>
void apply_common(const QosProfile& p, Qos& q) {
  q.reliability().kind = p.reliability == Reliability::reliable ? fdds::RELIABLE_RELIABILITY_QOS
                                                                : fdds::BEST_EFFORT_RELIABILITY_QOS;
  q.reliability().max_blocking_time = eprosima::fastrtps::Duration_t(1, 0);
  q.history().kind =
      p.history == History::keep_last ? fdds::KEEP_LAST_HISTORY_QOS : fdds::KEEP_ALL_HISTORY_QOS;
  q.history().depth = p.depth;
  q.durability().kind = p.durability == Durability::volatile_
                            ? fdds::VOLATILE_DURABILITY_QOS
                            : fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
  q.deadline().period = to_duration(p.deadline);
  q.liveliness().kind = fdds::AUTOMATIC_LIVELINESS_QOS;
  q.liveliness().lease_duration = to_duration(p.liveliness_lease);
  if (p.liveliness_lease.count() > 0) {
    q.liveliness().announcement_period = to_duration(p.liveliness_lease / 4);
  }
  q.ownership().kind =
      p.ownership == Ownership::shared ? fdds::SHARED_OWNERSHIP_QOS : fdds::EXCLUSIVE_OWNERSHIP_QOS;
  if (p.history == History::keep_all) {
    // Bounded: Fast DDS refuses keep-all with unlimited instances but limited samples.
    q.resource_limits().max_samples = 5000;
    q.resource_limits().max_instances = 10;
    q.resource_limits().max_samples_per_instance = 500;
  } else {
    // Instances without limit (0): Fast DDS's default of 10 made the 11th pick's PickRecord
    // (keyed by pick) fail to write, and a reader drop it.
    q.resource_limits().max_samples = 0;
    q.resource_limits().max_instances = 0;
    q.resource_limits().max_samples_per_instance = p.depth;
  }
  q.endpoint().history_memory_policy = frtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  q.data_sharing().off();
}

frtps::Locator_t udp_locator(const std::string& address) {
  frtps::Locator_t loc;
  loc.kind = LOCATOR_KIND_UDPv4;
  eprosima::fastrtps::rtps::IPLocator::setIPv4(loc, address);
  loc.port = 0;  // 0: the well-known ports of the domain
  return loc;
}

}  // namespace

class ParticipantImpl {
 public:
  explicit ParticipantImpl(const ParticipantOptions& options)
      : heartbeat_period_ms_(options.qos.transport.writer_heartbeat_ms) {
    const auto& t = options.qos.transport;
    fdds::DomainParticipantQos pqos;
    pqos.name(options.name.empty() ? "binpick" : options.name);
    pqos.transport().use_builtin_transports = false;
    if (t.shared_memory) {
      auto shm = std::make_shared<eprosima::fastdds::rtps::SharedMemTransportDescriptor>();
      shm->segment_size(t.shm_segment_bytes);
      pqos.transport().user_transports.push_back(shm);
    }
    auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
    const auto buffer = usable_socket_buffer(t.socket_buffer_bytes, "Fast DDS");
    udp->sendBufferSize = buffer;
    udp->receiveBufferSize = buffer;
    udp->maxMessageSize = t.max_message_bytes;
    udp->maxInitialPeersRange = t.max_participants_per_host;
    for (const auto& a : t.interfaces) udp->interfaceWhiteList.push_back(a);
    pqos.transport().user_transports.push_back(udp);
    pqos.transport().send_socket_buffer_size = buffer;
    pqos.transport().listen_socket_buffer_size = buffer;

    auto& builtin = pqos.wire_protocol().builtin;
    // A restarted service must be found within a second (DESIGN §6: a crash costs seconds): a
    // peer that misses its first announcements would otherwise wait for the next one, 3 s on.
    builtin.discovery_config.leaseDuration_announcementperiod = {1, 0};
    if (!t.peers.empty()) {
      for (const auto& peer : t.peers) builtin.initialPeersList.push_back(udp_locator(peer));
      // A metatraffic unicast locator of our own replaces the default multicast one, so
      // discovery is unicast only (loopback has no MULTICAST flag).
      builtin.metatrafficUnicastLocatorList.clear();
      if (t.interfaces.empty()) {
        builtin.metatrafficUnicastLocatorList.push_back(udp_locator("0.0.0.0"));
      } else {
        for (const auto& a : t.interfaces) {
          builtin.metatrafficUnicastLocatorList.push_back(udp_locator(a));
        }
      }
    }
    warn_if_ports_ephemeral(options.domain_id, t.max_participants_per_host);
    participant_ =
        fdds::DomainParticipantFactory::get_instance()->create_participant(options.domain_id, pqos);
    if (participant_ == nullptr) {
      throw std::runtime_error("Fast DDS: cannot create a participant on domain " +
                               std::to_string(options.domain_id));
    }
    fdds::PublisherQos publisher_qos = fdds::PUBLISHER_QOS_DEFAULT;
    fdds::SubscriberQos subscriber_qos = fdds::SUBSCRIBER_QOS_DEFAULT;
    if (!t.partition.empty()) {
      publisher_qos.partition().push_back(t.partition.c_str());
      subscriber_qos.partition().push_back(t.partition.c_str());
    }
    publisher_ = participant_->create_publisher(publisher_qos);
    subscriber_ = participant_->create_subscriber(subscriber_qos);
    if (publisher_ == nullptr || subscriber_ == nullptr) {
      throw std::runtime_error("Fast DDS: cannot create publisher/subscriber");
    }
  }

  ~ParticipantImpl() {
    participant_->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
  }

  fdds::Topic* topic(const std::string& name, const TypeSupport& type) {
    const std::lock_guard lock(mutex_);
    if (auto it = topics_.find(name); it != topics_.end()) {
      if (it->second->get_type_name() != type.name) {
        throw std::invalid_argument("topic '" + name + "' already used with type " +
                                    it->second->get_type_name());
      }
      return it->second;
    }
    if (participant_->find_type(type.name).empty()) {
      fdds::TypeSupport ts(type.make_type());
      if (ts.register_type(participant_) != ReturnCode_t::RETCODE_OK) {
        throw std::runtime_error(std::string("Fast DDS: cannot register type ") + type.name);
      }
    }
    auto* topic = participant_->create_topic(name, type.name, fdds::TOPIC_QOS_DEFAULT);
    if (topic == nullptr) throw std::runtime_error("Fast DDS: cannot create topic " + name);
    topics_.emplace(name, topic);
    return topic;
  }

  fdds::Publisher* publisher() { return publisher_; }
  std::uint32_t heartbeat_period_ms() const { return heartbeat_period_ms_; }
  fdds::Subscriber* subscriber() { return subscriber_; }

 private:
  std::uint32_t heartbeat_period_ms_;
  fdds::DomainParticipant* participant_ = nullptr;
  fdds::Publisher* publisher_ = nullptr;
  fdds::Subscriber* subscriber_ = nullptr;
  std::mutex mutex_;
  std::map<std::string, fdds::Topic*> topics_;
};

namespace {

class FastWriter final : public WriterImpl {
 public:
  FastWriter(ParticipantImpl& p, const std::string& topic, const TypeSupport& type,
             const QosProfile& qos)
      : participant_(p), type_(type), scratch_(type) {
    fdds::DataWriterQos wqos = fdds::DATAWRITER_QOS_DEFAULT;
    apply_common(qos, wqos);
    wqos.ownership_strength().value = static_cast<uint32_t>(qos.ownership_strength);
    // Frequent heartbeats: a Cyclone volatile reader syncs to a writer on its first
    // non-empty heartbeat and drops a sample whose fragments straddle that moment, so the
    // sync must come soon after matching, not 3 s later in the middle of a frame.
    wqos.reliable_writer_qos().times.heartbeatPeriod =
        to_duration(std::chrono::milliseconds(participant_.heartbeat_period_ms()));
    // Synchronous publishing: the lowest latency; write() hands the sample to the transports.
    wqos.publish_mode().kind = fdds::SYNCHRONOUS_PUBLISH_MODE;
    writer_ = p.publisher()->create_datawriter(p.topic(topic, type), wqos);
    if (writer_ == nullptr)
      throw std::runtime_error("Fast DDS: cannot create a writer on " + topic);
  }
  ~FastWriter() override { participant_.publisher()->delete_datawriter(writer_); }

  bool write(const void* sample) override {
    const std::lock_guard lock(mutex_);
    type_.to_vendor(sample, scratch_.get());
    if (!writer_->write(scratch_.get())) {
      LOG_WARN << "Fast DDS: write on " << writer_->get_topic()->get_name() << " failed";
      return false;
    }
    return true;
  }

  int matched() const override {
    fdds::PublicationMatchedStatus status;
    writer_->get_publication_matched_status(status);
    return status.current_count;
  }

 private:
  ParticipantImpl& participant_;
  const TypeSupport& type_;
  std::mutex mutex_;
  Scratch scratch_;
  fdds::DataWriter* writer_ = nullptr;
};

class FastReader final : public ReaderImpl, private fdds::DataReaderListener {
 public:
  FastReader(ParticipantImpl& p, const std::string& topic, const TypeSupport& type,
             const QosProfile& qos, ReaderEvents& events)
      : participant_(p), type_(type), events_(events), scratch_(type) {
    fdds::DataReaderQos rqos = fdds::DATAREADER_QOS_DEFAULT;
    apply_common(qos, rqos);
    reader_ = p.subscriber()->create_datareader(p.topic(topic, type), rqos, this,
                                                fdds::StatusMask::all());
    if (reader_ == nullptr)
      throw std::runtime_error("Fast DDS: cannot create a reader on " + topic);
  }
  ~FastReader() override {
    reader_->set_listener(nullptr);
    participant_.subscriber()->delete_datareader(reader_);
  }

  bool take_next(void* out) override {
    const std::lock_guard lock(mutex_);
    fdds::SampleInfo info;
    while (reader_->take_next_sample(scratch_.get(), &info) == ReturnCode_t::RETCODE_OK) {
      if (info.valid_data && !repeated(info)) {
        type_.from_vendor(scratch_.get(), out);
        return true;
      }
    }
    return false;
  }

  int matched() const override {
    fdds::SubscriptionMatchedStatus status;
    reader_->get_subscription_matched_status(status);
    return status.current_count;
  }

  LivelinessStatus liveliness() const override {
    fdds::LivelinessChangedStatus s;
    reader_->get_liveliness_changed_status(s);
    return {s.alive_count, s.not_alive_count, 0, 0};
  }

 private:
  void on_data_available(fdds::DataReader*) override { events_.data_available(); }
  void on_subscription_matched(fdds::DataReader*,
                               const fdds::SubscriptionMatchedStatus& s) override {
    events_.matched({s.current_count, s.total_count});
  }
  void on_liveliness_changed(fdds::DataReader*, const fdds::LivelinessChangedStatus& s) override {
    events_.liveliness(
        {s.alive_count, s.not_alive_count, s.alive_count_change, s.not_alive_count_change});
  }
  void on_requested_deadline_missed(fdds::DataReader*,
                                    const fdds::RequestedDeadlineMissedStatus& s) override {
    events_.deadline_missed(static_cast<int>(s.total_count));
  }

  // A sample whose writer sequence number is not above the last one taken from that writer
  // and instance. Under heavy load, Fast DDS 2.9 was seen here to hand one reliable sample
  // over twice (same-host, shm + UDP); the second copy is dropped, never passed on.
  bool repeated(const fdds::SampleInfo& info) {
    const auto& id = info.sample_identity;
    auto [it, inserted] =
        last_taken_.try_emplace({id.writer_guid(), info.instance_handle}, id.sequence_number());
    if (inserted) return false;
    if (id.sequence_number() <= it->second) {
      LOG_WARN << "Fast DDS: dropped a repeated sample on "
               << reader_->get_topicdescription()->get_name();
      return true;
    }
    it->second = id.sequence_number();
    return false;
  }

  ParticipantImpl& participant_;
  const TypeSupport& type_;
  ReaderEvents& events_;
  std::mutex mutex_;
  Scratch scratch_;
  std::map<std::pair<frtps::GUID_t, frtps::InstanceHandle_t>, frtps::SequenceNumber_t> last_taken_;
  fdds::DataReader* reader_ = nullptr;
};

}  // namespace

std::unique_ptr<WriterImpl> make_writer(ParticipantImpl& participant, const std::string& topic,
                                        const TypeSupport& type, const QosProfile& qos) {
  return std::make_unique<FastWriter>(participant, topic, type, qos);
}

std::unique_ptr<ReaderImpl> make_reader(ParticipantImpl& participant, const std::string& topic,
                                        const TypeSupport& type, const QosProfile& qos,
                                        ReaderEvents& events) {
  return std::make_unique<FastReader>(participant, topic, type, qos, events);
}

#define BINPICK_FAST_SUPPORT_IN(DomainNs, IdlNs, Name, IdlName)                              \
  template <>                                                                                \
  const TypeSupport& type_support<DomainNs::Name>() {                                        \
    return make_type_support<DomainNs::Name, IdlNs::Name, IdlNs::Name##PubSubType>(IdlName); \
  }
#define BINPICK_FAST_SUPPORT(Name) BINPICK_FAST_SUPPORT_IN(msg, ::binpick, Name, "binpick::" #Name)
BINPICK_TOPIC_TYPES(BINPICK_FAST_SUPPORT)
BINPICK_FAST_SUPPORT_IN(msg::sim, ::binpick::sim, World, "binpick::sim::World")

}  // namespace detail

Participant::Participant(const ParticipantOptions& options)
    : qos_((process::keep_large_allocations_warm(), options.qos)),
      domain_id_(options.domain_id),
      impl_(std::make_unique<detail::ParticipantImpl>(options)) {}
Participant::~Participant() = default;
const char* Participant::vendor() { return "fastdds"; }

}  // namespace binpick::bus
