#pragma once
// Resource: a named object shared by stages (the simulated world, a stereo rig's calibration,
// a serial port). Declared under `resources:` in a pipeline, created before any stage, handed
// to stages by name through their Resource parameters.
namespace rhecs {

class Resource {
 public:
  virtual ~Resource() = default;
  /// Bring any device behind the resource to a safe state. Called after a failed or
  /// interrupted run, after every stage's safeStop(). Must not throw.
  virtual void safeStop() noexcept {}
};

}  // namespace rhecs
