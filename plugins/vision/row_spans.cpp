#include "row_spans.hpp"

#include <algorithm>
#include <cassert>

namespace rhecs::vision {

void RowSpans::reach(int y) {
  assert(y >= top_);
  if (start_.empty()) start_.push_back(0);
  while (top_ + rows() <= y) start_.push_back(spans_.size());
}

void RowSpans::add(int y, int a, int b) {
  reach(y);
  assert(y == top_ + rows() - 1 && a <= b && (start_.back() == start_[start_.size() - 2] || spans_.back().b + 1 < a));
  spans_.push_back({a, b});
  start_.back() = spans_.size();
}

int RowSpans::count() const {
  int n = 0;
  for (const Span& s : spans_) n += s.size();
  return n;
}

namespace {

/// The union of `spans` (any order), as spans left to right that neither overlap nor touch.
void addUnion(std::vector<Span>& spans, int y, RowSpans& out) {
  std::sort(spans.begin(), spans.end(), [](const Span& l, const Span& r) { return l.a < r.a; });
  for (std::size_t i = 0; i < spans.size();) {
    Span u = spans[i];
    for (++i; i < spans.size() && spans[i].a <= u.b + 1; ++i) u.b = std::max(u.b, spans[i].b);
    out.add(y, u.a, u.b);
  }
}

/// The intersection of two rows' spans.
void intersect(std::span<const Span> l, std::span<const Span> r, std::vector<Span>& out) {
  out.clear();
  for (std::size_t i = 0, j = 0; i < l.size() && j < r.size();) {
    const int a = std::max(l[i].a, r[j].a), b = std::min(l[i].b, r[j].b);
    if (a <= b) out.push_back({a, b});
    if (l[i].b < r[j].b) ++i;
    else ++j;
  }
}

}  // namespace

RowSpans dilated(const RowSpans& s, std::span<const int> half_widths, const cv::Rect& clip) {
  RowSpans out;
  dilate(s, half_widths, clip, out);
  return out;
}

RowSpans eroded3x3(const RowSpans& s, const cv::Rect& frame) {
  RowSpans out;
  erode3x3(s, frame, out);
  return out;
}

RowSpans holesFilled(const RowSpans& s, const cv::Rect& box) {
  RowSpans out;
  fillHoles(s, box, out);
  return out;
}

void dilate(const RowSpans& s, std::span<const int> half_widths, const cv::Rect& clip, RowSpans& out) {
  const int r = static_cast<int>(half_widths.size()) / 2;
  const int y0 = std::max(s.top() - r, clip.y), y1 = std::min(s.top() + s.rows() - 1 + r, clip.y + clip.height - 1);
  out.clear(y0);
  thread_local std::vector<Span> gathered;
  for (int y = y0; y <= y1; ++y) {
    out.reach(y);
    gathered.clear();
    for (int dy = -r; dy <= r; ++dy) {
      const int w = half_widths[static_cast<std::size_t>(dy + r)];
      for (const Span& k : s.row(y + dy)) {
        const int a = std::max(k.a - w, clip.x), b = std::min(k.b + w, clip.x + clip.width - 1);
        if (a <= b) gathered.push_back({a, b});
      }
    }
    addUnion(gathered, y, out);
  }
}

void erode3x3(const RowSpans& s, const cv::Rect& frame, RowSpans& out) {
  const bool edge_in = !frame.empty();
  // Each row eroded along itself first; a row beyond the frame is all in (where it counts).
  thread_local std::vector<std::vector<Span>> rows;
  const int n = s.rows();
  rows.resize(static_cast<std::size_t>(n) + 2);
  for (int r = -1; r <= n; ++r) {
    std::vector<Span>& h = rows[static_cast<std::size_t>(r + 1)];
    h.clear();
    const int y = s.top() + r;
    if (edge_in && (y < frame.y || y >= frame.y + frame.height)) {
      h.push_back({frame.x - 1, frame.x + frame.width});  // wider than any span: the identity of ∩
      continue;
    }
    for (const Span& k : s.row(y)) {
      const int a = edge_in && k.a == frame.x ? k.a : k.a + 1;
      const int b = edge_in && k.b == frame.x + frame.width - 1 ? k.b : k.b - 1;
      if (a <= b) h.push_back({a, b});
    }
  }
  out.clear(s.top());
  thread_local std::vector<Span> two, three;
  for (int r = 0; r < n; ++r) {
    out.reach(s.top() + r);
    intersect(rows[static_cast<std::size_t>(r)], rows[static_cast<std::size_t>(r) + 1], two);
    intersect(two, rows[static_cast<std::size_t>(r) + 2], three);
    for (const Span& k : three) out.add(s.top() + r, k.a, k.b);
  }
}

void fillHoles(const RowSpans& s, const cv::Rect& box, RowSpans& out) {
  // The background's spans of each row of the box, and which of them the box's edge reaches.
  struct Gap {
    Span span;
    int row = 0;
    bool reached = false;
  };
  thread_local std::vector<Gap> gaps;
  thread_local std::vector<std::size_t> first, stack;
  gaps.clear(), first.assign(static_cast<std::size_t>(box.height) + 1, 0), stack.clear();
  const int left = box.x, right = box.x + box.width - 1;
  for (int r = 0; r < box.height; ++r) {
    first[static_cast<std::size_t>(r)] = gaps.size();
    int x = left;
    for (const Span& k : s.row(box.y + r)) {
      if (k.a > x) gaps.push_back({{x, k.a - 1}, r});
      x = k.b + 1;
    }
    if (x <= right) gaps.push_back({{x, right}, r});
  }
  first[static_cast<std::size_t>(box.height)] = gaps.size();
  for (std::size_t i = 0; i < gaps.size(); ++i) {
    Gap& g = gaps[i];
    if (g.row == 0 || g.row == box.height - 1 || g.span.a == left || g.span.b == right) g.reached = true, stack.push_back(i);
  }
  // 4-connected: a gap reaches those of the rows above and below that share a column with it.
  while (!stack.empty()) {
    const Gap g = gaps[stack.back()];
    stack.pop_back();
    for (const int r : {g.row - 1, g.row + 1}) {
      if (r < 0 || r >= box.height) continue;
      for (std::size_t j = first[static_cast<std::size_t>(r)]; j < first[static_cast<std::size_t>(r) + 1]; ++j)
        if (!gaps[j].reached && gaps[j].span.a <= g.span.b && gaps[j].span.b >= g.span.a) gaps[j].reached = true, stack.push_back(j);
    }
  }
  // Filled: all of the box but the reached background.
  out.clear(box.y);
  for (int r = 0; r < box.height; ++r) {
    out.reach(box.y + r);
    int x = left;
    for (std::size_t j = first[static_cast<std::size_t>(r)]; j < first[static_cast<std::size_t>(r) + 1]; ++j) {
      if (!gaps[j].reached) continue;
      if (gaps[j].span.a > x) out.add(box.y + r, x, gaps[j].span.a - 1);
      x = gaps[j].span.b + 1;
    }
    if (x <= right) out.add(box.y + r, x, right);
  }
}

}  // namespace rhecs::vision
