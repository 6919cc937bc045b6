/// @file error.hpp
/// @brief The molmra exception hierarchy and the `fail(...)` helper.
///
/// Every error that molmra reports derives from molmra::Error, which derives from
/// std::runtime_error. Functions never signal failure through a silent `bool`.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace molmra {

/// Base class of every molmra exception.
class Error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// A file could not be read or written, or its content is malformed.
/// The message names the file and, where known, the line or byte offset.
class IoError : public Error {
public:
    using Error::Error;
};

/// A mesh breaks an invariant (see molmra::validate), or an input mesh cannot be repaired.
class MeshError : public Error {
public:
    using Error::Error;
};

/// An argument or option is out of its documented range.
class InvalidArgument : public Error {
public:
    using Error::Error;
};

/// Long work was cancelled through a progress callback that returned false.
class Cancelled : public Error {
public:
    using Error::Error;
};

namespace detail {
template <class... Args>
std::string concat(Args&&... args) {
    std::ostringstream os;
    os.precision(17);
    (os << ... << std::forward<Args>(args));
    return os.str();
}
}  // namespace detail

/// Throws an exception of type E whose message is the concatenation of @p args
/// (streamed with operator<<). Example: `fail<IoError>(path, ":", line, ": bad count")`.
template <class E = Error, class... Args>
[[noreturn]] void fail(Args&&... args) {
    throw E(detail::concat(std::forward<Args>(args)...));
}

}  // namespace molmra
