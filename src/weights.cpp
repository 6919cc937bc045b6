#include "weights.hpp"

#include <cmath>

namespace molmra::detail {

namespace {

bool uniform(std::size_t n, double* w) {
    for (std::size_t j = 0; j < n; ++j) w[j] = 1.0 / static_cast<double>(n);
    return true;
}

bool normalize(std::size_t n, double* w) {
    double sum = 0.0, abs_sum = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
        if (!std::isfinite(w[j])) return false;
        sum += w[j];
        abs_sum += std::abs(w[j]);
    }
    if (!(sum > 1e-8 * abs_sum) || !(sum > 0.0) || abs_sum > 3.0 * sum) return false;
    const double inv = 1.0 / sum;
    for (std::size_t j = 0; j < n; ++j) w[j] *= inv;
    return true;
}

bool cotangent(const Vec3& x, const Vec3* r, std::size_t n, double* w) {
    for (std::size_t j = 0; j < n; ++j) w[j] = 0.0;
    // Triangle (x, r_j, r_{j+1}): the angle at r_{j+1} is opposite edge (x, r_j), the angle
    // at r_j is opposite edge (x, r_{j+1}).
    for (std::size_t j = 0; j < n; ++j) {
        const Vec3& a = r[j];
        const Vec3& b = r[(j + 1) % n];
        // corner at b: vectors b->x and b->a
        const Vec3 u1 = x - b, v1 = a - b;
        const Vec3 u2 = x - a, v2 = b - a;
        const double c1 = u1.cross(v1).norm(), c2 = u2.cross(v2).norm();
        const double s1 = u1.norm() * v1.norm(), s2 = u2.norm() * v2.norm();
        if (!(c1 > 1e-10 * s1) || !(c2 > 1e-10 * s2)) return false;
        w[j] += u1.dot(v1) / c1;
        w[(j + 1) % n] += u2.dot(v2) / c2;
    }
    return normalize(n, w);
}

bool mean_value(const Vec3& x, const Vec3* r, std::size_t n, double* w) {
    for (std::size_t j = 0; j < n; ++j) w[j] = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
        const Vec3 u = r[j] - x, v = r[(j + 1) % n] - x;
        const double lu = u.norm(), lv = v.norm();
        if (!(lu > 0.0) || !(lv > 0.0)) return false;
        const double denom = lu * lv + u.dot(v);
        if (!(denom > 1e-6 * lu * lv)) return false;
        const double t = u.cross(v).norm() / denom;  // tan(angle / 2)
        w[j] += t / lu;
        w[(j + 1) % n] += t / lv;
    }
    return normalize(n, w);
}

}  // namespace

WeightScheme relaxation_weights(const Vec3& x, const Vec3* ring, std::size_t n, bool closed,
                                WeightScheme requested, double* w) {
    if (!closed) {
        for (std::size_t j = 0; j < n; ++j) w[j] = 0.0;
        const double da = (ring[0] - x).norm(), db = (ring[n - 1] - x).norm();
        if (da + db > 0.0 && std::isfinite(da + db)) {
            w[0] = db / (da + db);
            w[n - 1] = da / (da + db);
        } else {
            w[0] = w[n - 1] = 0.5;
        }
        if (n == 1) w[0] = 1.0;
        return requested;
    }
    if (requested == WeightScheme::Cotangent && cotangent(x, ring, n, w)) return WeightScheme::Cotangent;
    if (requested != WeightScheme::Uniform && mean_value(x, ring, n, w)) return WeightScheme::MeanValue;
    uniform(n, w);
    return WeightScheme::Uniform;
}

}  // namespace molmra::detail
