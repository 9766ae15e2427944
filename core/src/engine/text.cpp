#include "text.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <numeric>

namespace rhecs::text {

std::size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  std::iota(row.begin(), row.end(), 0);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

std::vector<std::string> closestMatches(std::string_view word, const std::vector<std::string>& candidates) {
  const std::size_t limit = std::max<std::size_t>(2, word.size() / 3);
  std::vector<std::pair<std::size_t, std::string>> scored;
  for (const std::string& c : candidates) {
    std::size_t d = editDistance(word, c);
    // A dotted type name also matches on its last part ("treshold" → "vision.threshold").
    if (auto dot = c.rfind('.'); dot != std::string::npos && word.find('.') == std::string_view::npos)
      d = std::min(d, editDistance(word, std::string_view(c).substr(dot + 1)));
    if (d <= limit) scored.emplace_back(d, c);
  }
  std::stable_sort(scored.begin(), scored.end(), [](auto& x, auto& y) { return x.first < y.first; });
  std::vector<std::string> out;
  for (std::size_t i = 0; i < scored.size() && i < 3; ++i) out.push_back(scored[i].second);
  return out;
}

std::string didYouMean(std::string_view word, const std::vector<std::string>& candidates) {
  auto close = closestMatches(word, candidates);
  if (close.empty()) return "";
  return " (did you mean " + quoteList(close) + "?)";
}

std::string join(const std::vector<std::string>& items, std::string_view sep) {
  if (items.empty()) return "(none)";
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i) out += sep;
    out += items[i];
  }
  return out;
}

std::string quoteList(const std::vector<std::string>& items) {
  std::vector<std::string> q;
  for (auto& s : items) q.push_back("'" + s + "'");
  if (q.size() <= 1) return join(q);
  std::string out;
  for (std::size_t i = 0; i + 1 < q.size(); ++i) out += (i ? ", " : "") + q[i];
  return out + " or " + q.back();
}

std::string formatNumber(double v) {
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

std::optional<double> parseNumber(std::string_view s) {
  double v = 0;
  const auto res = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || res.ec != std::errc() || res.ptr != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

}  // namespace rhecs::text
