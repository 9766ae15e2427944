#pragma once
// Packet: an immutable value travelling on an edge of the pipeline graph.
//
// A packet holds a shared_ptr to a const value, so a frame's data is never copied between
// stages, and a type name checked both when the graph is built (port types must match) and
// when a stage reads it. Type names are strings rather than std::type_info because stages
// live in separately loaded shared libraries.
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace rhecs {

/// Specialise (with RHECS_PACKET_TYPE) for every type that travels between stages.
template <class T>
struct PacketTraits;  // static constexpr std::string_view name;

#define RHECS_PACKET_TYPE(Type, Name)                  \
  template <>                                          \
  struct rhecs::PacketTraits<Type> {                   \
    static constexpr std::string_view name = Name;     \
  }

class PacketTypeError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

class Packet {
 public:
  Packet() = default;

  template <class T>
  static Packet of(T value) {
    return Packet(std::make_shared<const T>(std::move(value)), PacketTraits<T>::name);
  }
  template <class T>
  static Packet share(std::shared_ptr<const T> value) {
    return Packet(std::move(value), PacketTraits<T>::name);
  }

  bool empty() const { return !data_; }
  std::string_view typeName() const { return type_; }

  template <class T>
  const T& get() const {
    if (type_ != PacketTraits<T>::name)
      throw PacketTypeError("packet holds '" + std::string(type_) + "', read as '" +
                            std::string(PacketTraits<T>::name) + "'");
    return *static_cast<const T*>(data_.get());
  }
  template <class T>
  std::shared_ptr<const T> shared() const {
    (void)get<T>();
    return std::static_pointer_cast<const T>(data_);
  }

 private:
  Packet(std::shared_ptr<const void> data, std::string_view type)
      : data_(std::move(data)), type_(type) {}
  std::shared_ptr<const void> data_;
  std::string_view type_;
};

}  // namespace rhecs

// Scalar packet types every plugin may use.
RHECS_PACKET_TYPE(double, "double");
RHECS_PACKET_TYPE(std::int64_t, "int");
RHECS_PACKET_TYPE(bool, "bool");
RHECS_PACKET_TYPE(std::string, "string");
RHECS_PACKET_TYPE(std::vector<double>, "double[]");
