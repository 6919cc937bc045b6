/// @file callbacks.hpp
/// @brief Logger and progress callbacks shared by all long-running algorithms.
#pragma once

#include <functional>
#include <string_view>

namespace molmra {

/// Severity of a log message.
enum class LogLevel { Debug, Info, Warning };

/// Receives messages; warnings report every repair done to an input.
/// An empty function discards messages.
using Logger = std::function<void(LogLevel level, std::string_view message)>;

/// Receives progress: @p fraction in [0, 1] of the stage named @p stage.
/// Return false to cancel; the algorithm then throws molmra::Cancelled.
/// An empty function never cancels.
using Progress = std::function<bool(double fraction, std::string_view stage)>;

/// Sends @p message to @p log if it is set.
inline void log_message(const Logger& log, LogLevel level, std::string_view message) {
    if (log) log(level, message);
}

}  // namespace molmra
