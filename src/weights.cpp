#include "weights.hpp"

#include <cmath>
#include <limits>

namespace molmra::detail {

bool normalize_weights(std::size_t n, double* w) {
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

void face_cotangents(const Vec3& p0, const Vec3& p1, const Vec3& p2, double* cot) {
    const Vec3 e01 = p1 - p0, e02 = p2 - p0, e12 = p2 - p1;
    const double area2 = e01.cross(e02).squaredNorm();  // |cross|^2, the same at every corner
    const double l01 = e01.squaredNorm(), l02 = e02.squaredNorm(), l12 = e12.squaredNorm();
    // degenerate when the sine of a corner angle is below 1e-10
    if (!(area2 > 1e-20 * l01 * l02) || !(area2 > 1e-20 * l01 * l12) ||
        !(area2 > 1e-20 * l02 * l12)) {
        cot[0] = cot[1] = cot[2] = std::numeric_limits<double>::quiet_NaN();
        return;
    }
    const double inv = 1.0 / std::sqrt(area2);
    cot[0] = e01.dot(e02) * inv;
    cot[1] = -e01.dot(e12) * inv;
    cot[2] = e02.dot(e12) * inv;
}

namespace {

bool uniform(std::size_t n, double* w) {
    for (std::size_t j = 0; j < n; ++j) w[j] = 1.0 / static_cast<double>(n);
    return true;
}

bool cotangent(const Vec3& x, const Vec3* r, std::size_t n, double* w) {
    for (std::size_t j = 0; j < n; ++j) w[j] = 0.0;
    // Triangle (x, r_j, r_{j+1}): the angle at r_{j+1} is opposite edge (x, r_j), the angle
    // at r_j is opposite edge (x, r_{j+1}).
    double c[3];
    for (std::size_t j = 0; j < n; ++j) {
        face_cotangents(x, r[j], r[(j + 1) % n], c);
        w[j] += c[2];
        w[(j + 1) % n] += c[1];
    }
    return normalize_weights(n, w);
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
    return normalize_weights(n, w);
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
    if (requested == WeightScheme::Cotangent && cotangent(x, ring, n, w))
        return WeightScheme::Cotangent;
    if (requested != WeightScheme::Uniform && mean_value(x, ring, n, w))
        return WeightScheme::MeanValue;
    uniform(n, w);
    return WeightScheme::Uniform;
}

}  // namespace molmra::detail
