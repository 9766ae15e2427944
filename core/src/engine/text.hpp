#pragma once
// Small text helpers for messages (internal to core).
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rhecs::text {

std::size_t editDistance(std::string_view a, std::string_view b);
/// Up to three candidates close to `word`, closest first.
std::vector<std::string> closestMatches(std::string_view word, const std::vector<std::string>& candidates);
/// " (did you mean 'x'?)" or "" when nothing is close.
std::string didYouMean(std::string_view word, const std::vector<std::string>& candidates);
/// "a, b, c" (or "(none)").
std::string join(const std::vector<std::string>& items, std::string_view sep = ", ");
std::string quoteList(const std::vector<std::string>& items);
/// A double in the shortest form that reads back the same.
std::string formatNumber(double v);
/// The whole of `s` as a finite double (std::from_chars: no sign '+', no spaces); empty otherwise.
std::optional<double> parseNumber(std::string_view s);

}  // namespace rhecs::text
