#include "core/methods/mls.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "core/base/errors.h"

namespace deform {

namespace {

// Per-point kinds (≥ 0: the index of the control point the point sits on).
constexpr int kFit = -1;        // the closed-form fit
constexpr int kTranslate = -2;  // degenerate fit: f(v) = d + q*

// Control points within this fraction of their extent of one line are collinear.
constexpr double kCollinear = 1e-9;
// A per-point fit is degenerate when the weighted spread of the control points
// about p* is this small against the squared distance from v to p* (rounding
// in p̂_j = p_j − p* would then dominate A_j) ...
constexpr double kSpread = 1e-20;
// ... or, for Affine, when Σ w p̂ p̂ᵀ has a condition number above 1/kConditioning.
constexpr double kConditioning = 1e-12;
// A warp source this close to a texel centre (px) reads that texel exactly.
constexpr double kSnap = 1e-6;
// Below this many point–control-point pairs a thread team costs more than it saves.
constexpr Eigen::Index kParallelWork = 1 << 14;

std::string at(const std::string& field, Eigen::Index i) { return field + "/" + std::to_string(i); }

void checkAlpha(double alpha) {
  if (!std::isfinite(alpha) || alpha <= 0)
    throw InvalidInput("alpha must be finite and > 0", "alpha");
}

void checkFiniteRows(const Eigen::MatrixX2d& m, const std::string& field, const char* what) {
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    if (!m.row(i).allFinite())
      throw InvalidInput(std::string(what) + " is not finite", at(field, i));
}

/// Checks a set of control points for `variant`: enough of them, finite,
/// distinct (the later of two equal ones is reported), and for Affine not
/// collinear.
void checkControlPoints(const Eigen::MatrixX2d& p, MlsVariant variant, const std::string& field) {
  const Eigen::Index n = p.rows(), need = minimumHandles(variant);
  if (n < need)
    throw InvalidInput(
        "MLS needs at least " + std::to_string(need) + " control points, got " + std::to_string(n),
        field);
  checkFiniteRows(p, field, "the control point");
  // Sorting by (x, y, index) puts equal points together, earliest first.
  std::vector<Eigen::Index> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) {
    if (p(a, 0) != p(b, 0)) return p(a, 0) < p(b, 0);
    if (p(a, 1) != p(b, 1)) return p(a, 1) < p(b, 1);
    return a < b;
  });
  Eigen::Index duplicate = n, original = 0;
  for (Eigen::Index k = 1, first = order[0]; k < n; ++k) {
    const Eigen::Index i = order[k], prev = order[k - 1];
    if (p(i, 0) == p(prev, 0) && p(i, 1) == p(prev, 1)) {
      if (i < duplicate) duplicate = i, original = first;
    } else {
      first = i;
    }
  }
  if (duplicate < n)
    throw InvalidInput("control point " + std::to_string(duplicate) +
                           " coincides with control point " + std::to_string(original),
                       at(field, duplicate));
  if (variant == MlsVariant::Affine) {
    // The line through p_0 and the point farthest from it: the others must
    // not all lie within kCollinear·|b − a| of it.
    const Eigen::Vector2d a = p.row(0).transpose();
    Eigen::Index far = 0;
    (p.rowwise() - a.transpose()).rowwise().squaredNorm().maxCoeff(&far);
    const Eigen::Vector2d axis = p.row(far).transpose() - a;
    const double length = axis.norm();
    double offLine = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Vector2d e = p.row(i).transpose() - a;
      offLine = std::max(offLine, std::abs(axis.x() * e.y() - axis.y() * e.x()) / length);
    }
    if (offLine <= kCollinear * length)
      throw InvalidInput("the affine variant needs control points that are not all on one line",
                         field);
  }
}

void checkTargets(const Eigen::MatrixX2d& targets, Eigen::Index count) {
  if (targets.rows() != count)
    throw InvalidInput("expected " + std::to_string(count) +
                           " targets (one per control point), got " +
                           std::to_string(targets.rows()),
                       "targets");
  checkFiniteRows(targets, "targets", "the target");
}

/// The MLS quantities of one point v for control points p: normalised
/// weights w, coefficients re (Affine: A_j; else Re A_j) and im (Im A_j; not
/// written for Affine), each #H long, and d = v − p*.
/// @return the point's kind: a control point index, kFit or kTranslate
int fitPoint(const Eigen::MatrixX2d& p, double vx, double vy, const MlsOptions& options, double* w,
             double* re, double* im, double& dx, double& dy) {
  const Eigen::Index n = p.rows();
  const double* px = p.col(0).data();
  const double* py = p.col(1).data();
  // Squared distances first (in w); the weights are scaled so that the
  // nearest control point has weight 1, which cannot overflow and leaves
  // every formula unchanged (they are homogeneous of degree 0 in w).
  double nearest = std::numeric_limits<double>::infinity();
  int nearestIndex = 0;
  for (Eigen::Index j = 0; j < n; ++j) {
    const double ex = px[j] - vx, ey = py[j] - vy;
    w[j] = ex * ex + ey * ey;
    if (w[j] < nearest) nearest = w[j], nearestIndex = static_cast<int>(j);
  }
  dx = dy = 0;
  if (nearest == 0) {
    std::fill(w, w + n, 0.0);
    std::fill(re, re + n, 0.0);
    if (options.variant != MlsVariant::Affine) std::fill(im, im + n, 0.0);
    return nearestIndex;
  }
  double sum = 0;
  for (Eigen::Index j = 0; j < n; ++j) {
    const double ratio = nearest / w[j];
    w[j] = options.alpha == 1.0 ? ratio : std::pow(ratio, options.alpha);
    sum += w[j];
  }
  const double inverseSum = 1 / sum;
  for (Eigen::Index j = 0; j < n; ++j) w[j] *= inverseSum;
  // d = v − p* = −Σ ŵ_j (p_j − v), kept relative to v for accuracy; p̂_j = (p_j − v) + d.
  for (Eigen::Index j = 0; j < n; ++j) {
    dx -= w[j] * (px[j] - vx);
    dy -= w[j] * (py[j] - vy);
  }
  double m00 = 0, m01 = 0, m11 = 0;  // M = Σ ŵ_j p̂_j p̂_jᵀ
  for (Eigen::Index j = 0; j < n; ++j) {
    const double hx = px[j] - vx + dx, hy = py[j] - vy + dy;
    m00 += w[j] * hx * hx;
    m01 += w[j] * hx * hy;
    m11 += w[j] * hy * hy;
  }
  const double mu = m00 + m11;  // μ_s = trace M
  const bool spread = mu > kSpread * (mu + dx * dx + dy * dy);
  if (options.variant == MlsVariant::Affine) {
    const double det = m00 * m11 - m01 * m01;
    if (!spread || !(det > kConditioning * mu * mu)) {
      std::fill(re, re + n, 0.0);
      return kTranslate;
    }
    // A_j = ŵ_j dᵀ M⁻¹ p̂_j = ŵ_j g·p̂_j with g = M⁻¹ d.
    const double gx = (m11 * dx - m01 * dy) / det, gy = (m00 * dy - m01 * dx) / det;
    for (Eigen::Index j = 0; j < n; ++j) {
      const double hx = px[j] - vx + dx, hy = py[j] - vy + dy;
      re[j] = w[j] * (gx * hx + gy * hy);
    }
    return kFit;
  }
  if (!spread) {
    std::fill(re, re + n, 0.0);
    std::fill(im, im + n, 0.0);
    return kTranslate;
  }
  // A_j = ŵ_j conj(p̂_j) d / μ_s: real part p̂_j·d, imaginary part p̂_j × d.
  const double inverseMu = 1 / mu;
  for (Eigen::Index j = 0; j < n; ++j) {
    const double hx = px[j] - vx + dx, hy = py[j] - vy + dy;
    const double s = w[j] * inverseMu;
    re[j] = s * (hx * dx + hy * dy);
    im[j] = s * (hx * dy - hy * dx);
  }
  return kFit;
}

/// f(v) from the quantities of fitPoint and the #H targets (qx, qy).
inline void evalPoint(const double* qx, const double* qy, Eigen::Index n, MlsVariant variant,
                      int kind, const double* w, const double* re, const double* im, double dx,
                      double dy, double& fx, double& fy) {
  if (kind >= 0) {
    fx = qx[kind];
    fy = qy[kind];
    return;
  }
  double sx = 0, sy = 0;  // q*
  for (Eigen::Index j = 0; j < n; ++j) {
    sx += w[j] * qx[j];
    sy += w[j] * qy[j];
  }
  if (kind == kTranslate) {
    fx = sx + dx;
    fy = sy + dy;
    return;
  }
  double ux = 0, uy = 0;  // Σ A_j q̂_j
  if (variant == MlsVariant::Affine) {
    for (Eigen::Index j = 0; j < n; ++j) {
      ux += re[j] * (qx[j] - sx);
      uy += re[j] * (qy[j] - sy);
    }
  } else {
    for (Eigen::Index j = 0; j < n; ++j) {
      const double hx = qx[j] - sx, hy = qy[j] - sy;
      ux += hx * re[j] - hy * im[j];
      uy += hx * im[j] + hy * re[j];
    }
  }
  if (variant == MlsVariant::Rigid) {
    // Same direction as the similarity's f⃗, length |d|; no rotation if f⃗ = 0.
    const double length = std::sqrt(ux * ux + uy * uy);
    if (length > 0 && std::isfinite(length)) {
      const double s = std::sqrt(dx * dx + dy * dy) / length;
      ux *= s;
      uy *= s;
    } else {
      ux = dx;
      uy = dy;
    }
  }
  fx = sx + ux;
  fy = sy + uy;
}

/// mlsDeform without the checks; O(#H) scratch per thread.
Eigen::MatrixX2d deformUnchecked(const Eigen::MatrixX2d& rest, const Eigen::MatrixX2d& targets,
                                 const Eigen::MatrixX2d& points, const MlsOptions& options) {
  const Eigen::Index nv = points.rows(), nh = rest.rows();
  Eigen::MatrixX2d out(nv, 2);
  const double* qx = targets.col(0).data();
  const double* qy = targets.col(1).data();
#pragma omp parallel if (nv * nh > kParallelWork)
  {
    std::vector<double> w(nh), re(nh), im(nh);
#pragma omp for schedule(static)
    for (Eigen::Index i = 0; i < nv; ++i) {
      double dx, dy, fx, fy;
      const int kind = fitPoint(rest, points(i, 0), points(i, 1), options, w.data(), re.data(),
                                im.data(), dx, dy);
      evalPoint(qx, qy, nh, options.variant, kind, w.data(), re.data(), im.data(), dx, dy, fx, fy);
      out(i, 0) = fx;
      out(i, 1) = fy;
    }
  }
  return out;
}

void checkImage(const ImageRgba8& image) {
  if (image.width <= 0 || image.height <= 0) throw InvalidInput("the image is empty", "image");
  if (image.pixels.size() != 4ull * static_cast<unsigned long long>(image.width) *
                                 static_cast<unsigned long long>(image.height))
    throw InvalidInput("the image needs 4·width·height bytes", "image");
}

/// Snaps a texel coordinate u ∈ [0, size − 1] to its texel and fraction.
inline void texelOf(double u, int size, int& i0, int& i1, double& f) {
  i0 = static_cast<int>(std::floor(u));
  f = u - i0;
  if (f < kSnap) {
    f = 0;
  } else if (f > 1 - kSnap) {
    ++i0;
    f = 0;
  }
  i0 = std::min(i0, size - 1);
  i1 = std::min(i0 + 1, size - 1);
}

/// Reads the image at (sx, sy) (pixels, texel centres at half-integers) into out.
inline void sample(const ImageRgba8& image, double sx, double sy,
                   const std::array<std::uint8_t, 4>& background, std::uint8_t* out) {
  const int width = image.width, height = image.height;
  if (!(sx >= 0 && sx <= width && sy >= 0 && sy <= height)) {  // also catches NaN
    std::copy(background.begin(), background.end(), out);
    return;
  }
  int x0, x1, y0, y1;
  double fx, fy;
  texelOf(std::clamp(sx - 0.5, 0.0, width - 1.0), width, x0, x1, fx);
  texelOf(std::clamp(sy - 0.5, 0.0, height - 1.0), height, y0, y1, fy);
  const std::uint8_t* px = image.pixels.data();
  const auto texel = [&](int x, int y) { return px + 4 * (static_cast<size_t>(y) * width + x); };
  if (fx == 0 && fy == 0) {
    std::copy(texel(x0, y0), texel(x0, y0) + 4, out);
    return;
  }
  // Premultiplied bilinear: colours weighted by weight × alpha.
  const int xs[4] = {x0, x1, x0, x1}, ys[4] = {y0, y0, y1, y1};
  const double ws[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
  double c[3] = {0, 0, 0}, a = 0;
  for (int k = 0; k < 4; ++k) {
    if (ws[k] == 0) continue;
    const std::uint8_t* t = texel(xs[k], ys[k]);
    const double wa = ws[k] * t[3];
    a += wa;
    for (int ch = 0; ch < 3; ++ch) c[ch] += wa * t[ch];
  }
  // Rounded to nearest; the values are in [0, 255] up to rounding.
  const auto toByte = [](double v) {
    return static_cast<std::uint8_t>(std::min(static_cast<int>(v + 0.5), 255));
  };
  const double inverseAlpha = a > 0 ? 1 / a : 0;
  for (int ch = 0; ch < 3; ++ch) out[ch] = toByte(c[ch] * inverseAlpha);
  out[3] = toByte(a);
}

/// Pixel positions (integers) of the grid lines along one axis: multiples of
/// cellSize, then the last pixel.
std::vector<int> gridLines(int size, int cellSize) {
  std::vector<int> lines;
  for (int x = 0; x < size - 1; x += cellSize) lines.push_back(x);
  lines.push_back(size - 1);
  return lines;
}

/// For each pixel along an axis: the grid cell it lies in and its fraction.
struct CellOf {
  std::vector<int> cell;
  std::vector<double> t;
};
CellOf cellsOf(const std::vector<int>& lines, int size) {
  CellOf c{std::vector<int>(size), std::vector<double>(size)};
  const int cells = static_cast<int>(lines.size()) - 1;
  for (int x = 0, k = 0; x < size; ++x) {
    while (k + 1 < cells && x >= lines[k + 1]) ++k;
    c.cell[x] = k;
    c.t[x] = cells == 0 ? 0.0 : static_cast<double>(x - lines[k]) / (lines[k + 1] - lines[k]);
  }
  return c;
}

}  // namespace

int minimumHandles(MlsVariant variant) { return variant == MlsVariant::Affine ? 3 : 2; }

MlsDeformer::MlsDeformer(Eigen::MatrixX2d restHandles, Eigen::MatrixX2d points, MlsOptions options)
    : rest_(std::move(restHandles)), points_(std::move(points)), options_(options) {
  checkAlpha(options_.alpha);
  checkControlPoints(rest_, options_.variant, "rest");
  checkFiniteRows(points_, "points", "the point");
  const Eigen::Index nv = points_.rows(), nh = rest_.rows();
  const bool complex = options_.variant != MlsVariant::Affine;
  weights_.resize(nv, nh);
  coeffRe_.resize(nv, nh);
  if (complex) coeffIm_.resize(nv, nh);
  offsets_.resize(nv, 2);
  kind_.resize(nv);
  // O(#V·#H): one closed-form fit per point.
#pragma omp parallel for schedule(static) if (nv * nh > kParallelWork)
  for (Eigen::Index i = 0; i < nv; ++i) {
    double dx, dy;
    kind_[i] = fitPoint(rest_, points_(i, 0), points_(i, 1), options_, weights_.row(i).data(),
                        coeffRe_.row(i).data(), complex ? coeffIm_.row(i).data() : nullptr, dx, dy);
    offsets_(i, 0) = dx;
    offsets_(i, 1) = dy;
  }
}

Eigen::MatrixX2d MlsDeformer::solve(const Eigen::MatrixX2d& targets) const {
  const Eigen::Index nv = points_.rows(), nh = rest_.rows();
  checkTargets(targets, nh);
  Eigen::MatrixX2d out(nv, 2);
  const double* qx = targets.col(0).data();
  const double* qy = targets.col(1).data();
  const bool complex = options_.variant != MlsVariant::Affine;
  // O(#V·#H).
#pragma omp parallel for schedule(static) if (nv * nh > kParallelWork)
  for (Eigen::Index i = 0; i < nv; ++i) {
    double fx, fy;
    evalPoint(qx, qy, nh, options_.variant, kind_[i], weights_.row(i).data(),
              coeffRe_.row(i).data(), complex ? coeffIm_.row(i).data() : nullptr, offsets_(i, 0),
              offsets_(i, 1), fx, fy);
    out(i, 0) = fx;
    out(i, 1) = fy;
  }
  return out;
}

Eigen::MatrixX2d mlsDeform(const Eigen::MatrixX2d& rest, const Eigen::MatrixX2d& targets,
                           const Eigen::MatrixX2d& points, const MlsOptions& options) {
  checkAlpha(options.alpha);
  checkControlPoints(rest, options.variant, "rest");
  checkTargets(targets, rest.rows());
  checkFiniteRows(points, "points", "the point");
  return deformUnchecked(rest, targets, points, options);
}

ImageRgba8 warpImage(const ImageRgba8& image, const Eigen::MatrixX2d& rest,
                     const Eigen::MatrixX2d& targets, const MlsWarpOptions& options) {
  checkImage(image);
  if (options.cellSize < 1) throw InvalidInput("cellSize must be at least 1", "cellSize");
  checkAlpha(options.mls.alpha);
  checkControlPoints(rest, options.mls.variant, "rest");
  checkTargets(targets, rest.rows());
  checkControlPoints(targets, options.mls.variant, "targets");

  const int width = image.width, height = image.height;
  const std::vector<int> xs = gridLines(width, options.cellSize);
  const std::vector<int> ys = gridLines(height, options.cellSize);
  const Eigen::Index nx = static_cast<Eigen::Index>(xs.size()),
                     ny = static_cast<Eigen::Index>(ys.size());
  Eigen::MatrixX2d nodes(nx * ny, 2);
  for (Eigen::Index j = 0; j < ny; ++j)
    for (Eigen::Index i = 0; i < nx; ++i) nodes.row(j * nx + i) << xs[i] + 0.5, ys[j] + 0.5;
  // Backward map: control points at the targets, carried to the rest positions.
  const Eigen::MatrixX2d sources = deformUnchecked(targets, rest, nodes, options.mls);

  const CellOf columns = cellsOf(xs, width), rows = cellsOf(ys, height);
  ImageRgba8 out{width, height, std::vector<std::uint8_t>(image.pixels.size())};
#pragma omp parallel
  {
    Eigen::MatrixX2d line(nx, 2);  // the row's sources at the grid columns
#pragma omp for schedule(static)
    for (int y = 0; y < height; ++y) {
      const Eigen::Index j0 = rows.cell[y], j1 = std::min<Eigen::Index>(j0 + 1, ny - 1);
      const double ty = rows.t[y];
      line = (1 - ty) * sources.middleRows(j0 * nx, nx) + ty * sources.middleRows(j1 * nx, nx);
      std::uint8_t* dst = out.pixels.data() + 4 * static_cast<size_t>(y) * width;
      for (int x = 0; x < width; ++x) {
        const Eigen::Index i0 = columns.cell[x], i1 = std::min<Eigen::Index>(i0 + 1, nx - 1);
        const double tx = columns.t[x];
        const double sx = (1 - tx) * line(i0, 0) + tx * line(i1, 0);
        const double sy = (1 - tx) * line(i0, 1) + tx * line(i1, 1);
        sample(image, sx, sy, options.background, dst + 4 * x);
      }
    }
  }
  return out;
}

}  // namespace deform
