// eval.task_error: how well a task (control.pick_place) did, from the simulator's truth: at the
// end of each phase, the true distance of the fingertip from the phase's true target (the
// target's feature where it truly was when the phase began, plus the phase's offset); at the
// end of the run, where the object truly came to rest.
#include <cmath>
#include <cstdio>
#include <map>

#include "rhecs/domain/types.hpp"
#include "rhecs/rhecs.hpp"

namespace rhecs::eval {

class TaskError : public Stage {
 public:
  static StageContract contract() {
    return StageContract("eval.task_error",
                         "Evaluation sink: per task phase, its frames and the true fingertip error at its end (mm); the "
                         "object's true final position against its place target.")
        .input<GroundTruth>("truth", "the simulator's ground truth")
        .input<TaskState>("task", "the task's state")
        .param("tip_feature", std::string("fingertip"), "the fingertip's feature name")
        .param("object_feature", std::string("object_marker"), "the feature the object is placed by")
        .param("pad_feature", std::string("pad"), "the place pad's feature name")
        .param("place_offset_m", std::vector<double>{0.01, 0, 0.01}, "where the object feature should come to rest, from the pad feature")
        .size(3).unit("m")
        .evaluation();
  }
  explicit TaskError(const Config& c)
      : tip_(c.param<std::string>("tip_feature")), object_(c.param<std::string>("object_feature")),
        pad_(c.param<std::string>("pad_feature")) {
    const auto o = c.param<std::vector<double>>("place_offset_m");
    place_offset_ = {o[0], o[1], o[2]};
  }

  void process(Frame& f) override {
    const GroundTruth& truth = f.in<GroundTruth>("truth");
    const TaskState& task = f.in<TaskState>("task");
    if (task.phase != phase_) {  // a phase begins: where is its target truly?
      phase_ = task.phase, phase_start_ = f.index();
      target_ = trueTarget(truth, task);
      if (!task.target_feature.empty() && !target_)
        throw std::runtime_error("no ground truth for the task's target feature '" + task.target_feature + "'");
    }
    if (task.arrived && target_) {
      const double mm = (world(truth, tip_) - *target_).norm() * 1e3;
      f.log().info(formatted("%-8s %5llu frames, true tip error %.3f mm", phase_.c_str(),
                             static_cast<unsigned long long>(f.index() - phase_start_ + 1), mm));
      error_mm_[phase_] = mm;
    }
    final_object_error_mm_ = (world(truth, object_) - (world(truth, pad_) + place_offset_)).norm() * 1e3;
    success_ = task.next_phase == "done";
  }

  Metrics summary() const override {
    Metrics m;
    for (const auto& [phase, mm] : error_mm_) m.emplace_back(phase + "_error_mm", mm);
    m.emplace_back("object_on_pad_error_mm", final_object_error_mm_);
    m.emplace_back("success", success_ ? 1.0 : 0.0);
    return m;
  }

 private:
  static Eigen::Vector3d world(const GroundTruth& t, const std::string& name) {
    const FeatureTruth* f = t.find(name);
    if (!f) throw std::runtime_error("no ground truth for a feature named '" + name + "'");
    return f->world_m;
  }
  std::string tip_, object_, pad_;
  Eigen::Vector3d place_offset_;
  std::string phase_;
  std::uint64_t phase_start_ = 0;
  std::optional<Eigen::Vector3d> target_;
  std::map<std::string, double> error_mm_;
  double final_object_error_mm_ = NAN;
  bool success_ = false;
};

RHECS_REGISTER_STAGE(TaskError);

}  // namespace rhecs::eval
