#pragma once
/**
 * \file check.hpp
 * \brief The two exception types of the core and the one checking macro that throws them.
 *
 * The library never aborts, exits or logs fatally: every failure is an exception that the
 * caller (the Python binding, the render_orbits tool) turns into its own error report.
 *  - ArgumentError: the caller passed a value outside the documented contract
 *    (Python: ValueError).
 *  - RenderError: GL, EGL, OSMesa, import or file failure (Python: orbitnet.RenderError,
 *    a RuntimeError). The message names the file or the API call and carries its error code.
 */
#include <sstream>
#include <stdexcept>
#include <string>

namespace orbit {

/// A caller-supplied value is outside the documented contract.
class ArgumentError : public std::invalid_argument {
public:
    using std::invalid_argument::invalid_argument;
};

/// A GL/EGL/OSMesa, importer or file-system failure.
class RenderError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

namespace detail {
/// Concatenate any streamable arguments into one message.
template <typename... Args>
std::string format(Args&&... args) {
    std::ostringstream os;
    (os << ... << args);
    return os.str();
}
}  // namespace detail

}  // namespace orbit

/// Throw `orbit::ExcType` with the streamed message when `cond` is false.
#define ORBIT_CHECK_T(ExcType, cond, ...)                                   \
    do {                                                                    \
        if (!(cond)) throw ExcType(::orbit::detail::format(__VA_ARGS__));   \
    } while (0)

/// Argument check: throws orbit::ArgumentError (Python ValueError).
#define ORBIT_CHECK_ARG(cond, ...) ORBIT_CHECK_T(::orbit::ArgumentError, cond, __VA_ARGS__)
/// Runtime check: throws orbit::RenderError (Python orbitnet.RenderError).
#define ORBIT_CHECK(cond, ...) ORBIT_CHECK_T(::orbit::RenderError, cond, __VA_ARGS__)
