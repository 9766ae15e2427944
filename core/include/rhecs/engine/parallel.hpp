#pragma once
// A stereo stage's two views on two cores: the one way stages run work in parallel themselves.

namespace rhecs {

namespace detail {
/// The view as a plain function and its object: no std::function, so no allocation a frame.
void forBothViews(void (*call)(const void* view, int i), const void* view);
}  // namespace detail

/// Runs view(0) and view(1) at once (the engine's oneTBB threads), and returns when both have.
///
/// Isolated: while the view that ends first waits for the other, its thread takes no task of
/// another stage, which could hold it far longer than the view it waits for, or wait for
/// something this stage holds (a table being made).
///
/// If a view throws, the other still runs to its end; then camera 1's exception is rethrown if
/// it threw, else camera 2's: the error a run reports does not depend on which ended first.
template <class View>
void forBothViews(const View& view) {
  detail::forBothViews([](const void* v, int i) { (*static_cast<const View*>(v))(i); }, &view);
}

}  // namespace rhecs
