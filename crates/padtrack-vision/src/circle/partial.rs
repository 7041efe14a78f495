//! A circle measured from its visible boundary: the fallback for a circle
//! that failed the full measurement because part of it is covered (a
//! cable, a finger) or outside the image.
//!
//! 1. **Edge points.** [`PARTIAL_RAYS`] rays are walked from a start pixel
//!    of the colour until the colour ends (a `Walk`: gaps of one pixel
//!    and glare bridged); a ray that leaves the image gives no point. Along each ray
//!    the edge is where the score s = Δ̂·BGR (Δ = inside − outside colour,
//!    bilinear samples every [`EDGE_PROFILE_STEP_PX`]) crosses halfway
//!    between its inside and outside levels: the 50 % contour of a blurred
//!    edge, in raw pixels. Each point is carried through the lens model to
//!    the bed, where the pad is a circle of the known radius R. A second
//!    set of rays starts nearer the visible arc's middle once a first fit
//!    exists.
//! 2. **RANSAC with the known radius.** Every pair of points p, q at least
//!    [`MIN_PAIR_SEPARATION_R`]·R apart gives the two centres at distance R
//!    from both, c = m ± √(R² − |pq|²/4)·n̂ (m the midpoint, n̂ normal to
//!    pq); the centre with most inliers (| |p − c| − R | ≤
//!    [`INLIER_MM`], and the ray leaving the colour outward, (p − c)·d > 0)
//!    wins, ties to the smaller Σ residual². Points on the occluder's own
//!    edge lie inside the circle and are outliers.
//! 3. **Least squares.** Gauss–Newton on the inliers with R fixed,
//!    minimising Σ (|p − c| − R)²; the centre's covariance is
//!    σ²·(JᵀJ)⁻¹ with σ² = Σ e²/(n − 2).
//! 4. **Conditioning.** Kept only with at least [`MIN_EDGE_INLIERS`]
//!    inliers spanning an arc of [`MIN_VISIBLE_ARC_DEG`] or more (2π less
//!    the largest gap between inlier angles), an RMS residual of at most
//!    [`MAX_EDGE_RMS_MM`], a free-radius fit within
//!    [`MAX_FREE_RADIUS_DEVIATION`] of R (a blob of another size is no pad)
//!    and at most [`MAX_OUTSIDE_COLOUR_FRACTION`] of a ring just outside
//!    the fitted circle of the colour (the blob does not go on beyond it),
//!    and a surround on the visible arc darker than the pad
//!    ([`MAX_SURROUND_TO_PAD_BRIGHTNESS`]: the pads lie on the robot's dark
//!    top, floor clutter does not).
//!    The circle's `visible_fraction` is the inliers' arc over 2π.

use padtrack_types::{BedPoint, PadColour, PixelPoint};

use super::{Circle, CircleFinder, Levels, RING_OFFSET_PX, Reject, Walk, round_i32, uncertainty};

/// Rays walked from each start pixel.
pub const PARTIAL_RAYS: usize = 32;
/// Step of the bilinear edge profile along a ray, raw px.
pub const EDGE_PROFILE_STEP_PX: f64 = 0.25;
/// A ray's profile starts this far inside its last pixel of the colour and
/// ends this far beyond it, raw px.
const EDGE_PROFILE_REACH_PX: f64 = 2.0;
/// A ray is walked at most this many expected radii.
const MAX_RAY_RADII: f64 = 2.5;
/// Pairs of edge points closer than this many radii give no hypothesis
/// (their centres are ill-conditioned).
pub const MIN_PAIR_SEPARATION_R: f64 = 0.5;
/// An edge point this close to the hypothesised circle is an inlier, mm on
/// the bed (≈ 0.3 px at the realistic profile's 3.3 mm/px).
pub const INLIER_MM: f64 = 1.0;
/// Fewest inlier edge points of an accepted partial circle.
pub const MIN_EDGE_INLIERS: usize = 10;
/// Fewest inliers of the first rays' fit, which only places the second
/// rays' start (rays from a seed beside the occluder see little edge).
const MIN_FIRST_INLIERS: usize = 5;
/// Smallest arc the inliers must span, degrees (half a circle cut by a
/// straight line through its centre shows 180°).
pub const MIN_VISIBLE_ARC_DEG: f64 = 120.0;
/// Largest RMS distance of the inliers from the fitted circle, mm.
pub const MAX_EDGE_RMS_MM: f64 = 0.8;
/// Largest relative deviation of the free-radius fit from the pad radius.
pub const MAX_FREE_RADIUS_DEVIATION: f64 = 0.08;
/// Largest share of the in-image ring samples just outside the fitted
/// circle that may be of the colour.
pub const MAX_OUTSIDE_COLOUR_FRACTION: f64 = 0.15;
/// Samples on the outside ring.
const OUTSIDE_SAMPLES: usize = 32;
/// Largest ratio of the surround's brightness (B + G + R, median over the
/// inlier rays just beyond the edge) to the pad's: the pads lie on the
/// robot's dark top (≈ 0.25–0.4 on the realistic palette), a lone
/// pad-coloured disc on the floor does not (≈ 1–1.5), so partial views of
/// floor clutter make no robot.
pub const MAX_SURROUND_TO_PAD_BRIGHTNESS: f32 = 0.6;
/// Gauss–Newton iterations of the fixed- and the free-radius fit.
const FIT_ITERATIONS: usize = 8;

/// A least-squares fit: centre (mm), radius (mm), the inliers (bed, mm),
/// the centre's normal matrix JᵀJ as (a₁₁, a₁₂, a₂₂) and Jᵀ·1 (the
/// centre's residual gradients summed, see `uncertainty::partial_fit`).
type LeastSquares = ([f64; 2], f64, Vec<[f64; 2]>, [f64; 3], [f64; 2]);
/// A normal matrix with a smaller determinant is singular (mm⁻² scale).
const SINGULAR_DETERMINANT: f64 = 1e-12;

/// An edge point: on the bed (mm) and the ray's direction there.
#[derive(Debug, Clone, Copy)]
struct EdgePoint {
    bed: [f64; 2],
    /// Unit direction of the ray on the bed, outward.
    outward: [f64; 2],
    /// B + G + R just outside the edge along the ray.
    outside_sum: f32,
    /// B + G + R just inside the edge along the ray (the pad's).
    inside_sum: f32,
}

/// Edge points of one circle, bounded by the rays walked.
#[derive(Debug, Default)]
struct Edges {
    points: Vec<EdgePoint>,
    /// Pixel bounds the rays reached (u0, v0, u1, v1).
    explored: [i32; 4],
    /// Σ of the rays' inside-minus-outside levels and their count.
    contrast_sum: f64,
}

/// The result of a fit with the known radius.
#[derive(Debug, Clone, Copy)]
struct Fit {
    centre: [f64; 2],
    inliers: usize,
    sum_sq: f64,
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

impl CircleFinder<'_> {
    /// BGR at a sub-pixel raw position (bilinear; positions are clamped to
    /// the image).
    fn bilinear(&self, u: f64, v: f64) -> [f32; 3] {
        let u = u.clamp(0.0, f64::from(self.width - 1));
        let v = v.clamp(0.0, f64::from(self.height - 1));
        let (u0, v0) = (u.floor() as i32, v.floor() as i32);
        let (u1, v1) = ((u0 + 1).min(self.width - 1), (v0 + 1).min(self.height - 1));
        let (fu, fv) = ((u - f64::from(u0)) as f32, (v - f64::from(v0)) as f32);
        let px = |u: i32, v: i32| {
            let (b, g, r) = self.bgr(u, v);
            [f32::from(b), f32::from(g), f32::from(r)]
        };
        let (a, b, c, d) = (px(u0, v0), px(u1, v0), px(u0, v1), px(u1, v1));
        std::array::from_fn(|k| {
            (a[k] * (1.0 - fu) + b[k] * fu) * (1.0 - fv) + (c[k] * (1.0 - fu) + d[k] * fu) * fv
        })
    }

    /// Walks [`PARTIAL_RAYS`] rays from (su, sv) (a pixel of the colour)
    /// and appends their edge points.
    fn edge_points(&self, colour: PadColour, su: f64, sv: f64, r_exp: f64, edges: &mut Edges) {
        let max_steps = (MAX_RAY_RADII * r_exp).ceil() as i32 + 2;
        let inside_colour = self.bilinear(su, sv);
        for k in 0..PARTIAL_RAYS {
            let phi = std::f64::consts::TAU * (k as f64 + 0.5) / PARTIAL_RAYS as f64;
            let (c, s) = (phi.cos(), phi.sin());
            let mut walk = Walk::default();
            let mut step = 1;
            let mut cut = false;
            while walk.goes_on(step) {
                let (u, v) = (
                    round_i32(su + f64::from(step) * c),
                    round_i32(sv + f64::from(step) * s),
                );
                if step > max_steps || !self.inside(u, v) {
                    cut = true;
                    break;
                }
                edges.explored[0] = edges.explored[0].min(u);
                edges.explored[1] = edges.explored[1].min(v);
                edges.explored[2] = edges.explored[2].max(u);
                edges.explored[3] = edges.explored[3].max(v);
                let (b, g, r) = self.bgr(u, v);
                walk.step(step, self.classifier.is(colour, b, g, r), b, g, r);
                step += 1;
            }
            // A ray cut by the border or its limit shows no edge.
            let (last, _) = walk.end();
            if cut || last == 0 {
                continue;
            }
            // The edge: where s crosses halfway from inside to outside.
            let t_out = f64::from(last) + EDGE_PROFILE_REACH_PX;
            let outside = self.bilinear(su + t_out * c, sv + t_out * s);
            let delta: [f32; 3] = std::array::from_fn(|j| inside_colour[j] - outside[j]);
            let project = |p: [f32; 3]| delta[0] * p[0] + delta[1] * p[1] + delta[2] * p[2];
            let (s_in, s_out) = (project(inside_colour), project(outside));
            let contrast = s_in - s_out;
            let delta_norm = delta.iter().map(|d| d * d).sum::<f32>().sqrt();
            if delta_norm.is_nan()
                || delta_norm <= super::MIN_CONTRAST_GREY
                || contrast.is_nan()
                || contrast <= 0.0
            {
                continue;
            }
            let half = 0.5 * (s_in + s_out);
            let t0 = (f64::from(last) - EDGE_PROFILE_REACH_PX).max(0.0);
            // Of several downward crossings (noise), the one nearest the
            // colour's last pixel boundary.
            let expected = f64::from(last) + 0.5;
            let mut previous: Option<(f64, f32)> = None;
            let mut crossing: Option<f64> = None;
            let mut t = t0;
            while t <= t_out {
                let level = project(self.bilinear(su + t * c, sv + t * s));
                if let Some((tp, lp)) = previous {
                    if lp >= half && level < half {
                        let f = f64::from((lp - half) / (lp - level));
                        let at = tp + f * (t - tp);
                        if crossing.is_none_or(|x| (at - expected).abs() < (x - expected).abs()) {
                            crossing = Some(at);
                        }
                    }
                }
                previous = Some((t, level));
                t += EDGE_PROFILE_STEP_PX;
            }
            let Some(t_edge) = crossing else {
                continue;
            };
            let (eu, ev) = (su + t_edge * c, sv + t_edge * s);
            let inner = t_edge - 1.0;
            let (Ok(p), Ok(q)) = (
                self.camera.raw_to_bed(PixelPoint::new(eu, ev)),
                self.camera
                    .raw_to_bed(PixelPoint::new(su + inner * c, sv + inner * s)),
            ) else {
                continue;
            };
            let d = [p.x_mm - q.x_mm, p.y_mm - q.y_mm];
            let n = norm(d);
            if n.is_nan() || n <= 0.0 || !p.x_mm.is_finite() || !p.y_mm.is_finite() {
                continue;
            }
            edges.points.push(EdgePoint {
                bed: [p.x_mm, p.y_mm],
                outward: [d[0] / n, d[1] / n],
                outside_sum: outside.iter().sum(),
                inside_sum: self.bilinear(su + t0 * c, sv + t0 * s).iter().sum(),
            });
            edges.contrast_sum += f64::from(contrast / delta_norm);
        }
    }

    /// Inliers of a centre hypothesis: count and Σ residual².
    fn score(points: &[EdgePoint], centre: [f64; 2], radius: f64) -> (usize, f64) {
        let (mut n, mut sum_sq) = (0, 0.0);
        for p in points {
            let d = sub(p.bed, centre);
            let e = norm(d) - radius;
            if e.abs() <= INLIER_MM && d[0] * p.outward[0] + d[1] * p.outward[1] > 0.0 {
                n += 1;
                sum_sq += e * e;
            }
        }
        (n, sum_sq)
    }

    /// RANSAC over every pair of points with the known radius.
    fn ransac(points: &[EdgePoint], radius: f64) -> Option<Fit> {
        let mut best: Option<Fit> = None;
        let min_sep = MIN_PAIR_SEPARATION_R * radius;
        for (i, p) in points.iter().enumerate() {
            for q in &points[i + 1..] {
                let pq = sub(q.bed, p.bed);
                let sep = norm(pq);
                if sep < min_sep || sep >= 2.0 * radius {
                    continue;
                }
                let h = (radius * radius - 0.25 * sep * sep).sqrt();
                let m = [0.5 * (p.bed[0] + q.bed[0]), 0.5 * (p.bed[1] + q.bed[1])];
                let n = [-pq[1] / sep, pq[0] / sep];
                for sign in [1.0, -1.0] {
                    let centre = [m[0] + sign * h * n[0], m[1] + sign * h * n[1]];
                    let (inliers, sum_sq) = Self::score(points, centre, radius);
                    let better = match best {
                        None => true,
                        Some(b) => {
                            inliers > b.inliers || (inliers == b.inliers && sum_sq < b.sum_sq)
                        }
                    };
                    if better {
                        best = Some(Fit {
                            centre,
                            inliers,
                            sum_sq,
                        });
                    }
                }
            }
        }
        best
    }

    /// Gauss–Newton with the radius fixed (`free_radius` false) or free,
    /// over the inliers of the current centre; returns the centre, the
    /// radius, the inliers and the 2×2 normal matrix JᵀJ of the centre.
    fn least_squares(
        points: &[EdgePoint],
        start: [f64; 2],
        radius: f64,
        free_radius: bool,
    ) -> Option<LeastSquares> {
        let (mut c, mut r) = (start, radius);
        let mut inliers: Vec<[f64; 2]> = Vec::with_capacity(points.len());
        let mut normal = [0.0; 3];
        let mut radial = [0.0; 2];
        for _ in 0..FIT_ITERATIONS {
            inliers.clear();
            inliers.extend(
                points
                    .iter()
                    .filter(|p| {
                        let d = sub(p.bed, c);
                        (norm(d) - r).abs() <= INLIER_MM
                            && d[0] * p.outward[0] + d[1] * p.outward[1] > 0.0
                    })
                    .map(|p| p.bed),
            );
            if inliers.len() < MIN_EDGE_INLIERS {
                return None;
            }
            // Residual e = |p − c| − r; ∂e/∂c = −(p − c)/|p − c|, ∂e/∂r = −1.
            let mut a = [[0.0f64; 3]; 3];
            let mut g = [0.0f64; 3];
            for p in &inliers {
                let d = sub(*p, c);
                let l = norm(d);
                if l.is_nan() || l <= 0.0 {
                    return None;
                }
                let j = [-d[0] / l, -d[1] / l, -1.0];
                let e = l - r;
                for x in 0..3 {
                    g[x] += j[x] * e;
                    for y in 0..3 {
                        a[x][y] += j[x] * j[y];
                    }
                }
            }
            normal = [a[0][0], a[0][1], a[1][1]];
            radial = [-a[0][2], -a[1][2]];
            let step = if free_radius {
                solve3(a, g)?
            } else {
                let det = a[0][0] * a[1][1] - a[0][1] * a[0][1];
                if det.is_nan() || det.abs() <= SINGULAR_DETERMINANT {
                    return None;
                }
                [
                    (a[1][1] * g[0] - a[0][1] * g[1]) / det,
                    (a[0][0] * g[1] - a[0][1] * g[0]) / det,
                    0.0,
                ]
            };
            c = [c[0] - step[0], c[1] - step[1]];
            r -= step[2];
            if !(c[0].is_finite() && c[1].is_finite() && r.is_finite() && r > 0.0) {
                return None;
            }
        }
        Some((c, r, inliers, normal, radial))
    }

    /// The fallback measurement of a circle of the colour around the seed
    /// (u0, v0) from its visible boundary (see the module's docs). `Err`
    /// carries the bounding box the rays explored, for skipping seeds.
    pub(crate) fn partial(
        &self,
        colour: PadColour,
        u0: i32,
        v0: i32,
    ) -> Result<Circle, (Reject, [i32; 4])> {
        let r_exp = self.expected_radius_px(u0, v0);
        let radius = self.limits.radius_mm;
        let mut edges = Edges {
            explored: [u0, v0, u0, v0],
            ..Edges::default()
        };
        if r_exp.is_nan() || r_exp <= 1.0 {
            return Err((Reject::Unmappable, edges.explored));
        }
        self.edge_points(colour, f64::from(u0), f64::from(v0), r_exp, &mut edges);
        let first = Self::ransac(&edges.points, radius)
            .filter(|f| f.inliers >= MIN_FIRST_INLIERS)
            .ok_or((Reject::Shape, edges.explored))?;
        // Second rays from nearer the middle of the visible part: halfway
        // from the centre toward the mean inlier direction.
        let mut mean = [0.0; 2];
        for p in &edges.points {
            let d = sub(p.bed, first.centre);
            if (norm(d) - radius).abs() <= INLIER_MM {
                mean = [mean[0] + d[0], mean[1] + d[1]];
            }
        }
        let l = norm(mean);
        if l > 0.0 {
            let start = BedPoint::new(
                first.centre[0] + 0.5 * radius * mean[0] / l,
                first.centre[1] + 0.5 * radius * mean[1] / l,
            );
            if let Ok(raw) = self.camera.bed_to_raw(start) {
                let (iu, iv) = (round_i32(raw.u), round_i32(raw.v));
                if raw.u.is_finite()
                    && raw.v.is_finite()
                    && self.inside(iu, iv)
                    && self.is(colour, iu, iv)
                {
                    self.edge_points(colour, raw.u, raw.v, r_exp, &mut edges);
                }
            }
        }
        let reject = |r| (r, edges.explored);
        let fit = Self::ransac(&edges.points, radius)
            .filter(|f| f.inliers >= MIN_EDGE_INLIERS)
            .ok_or(reject(Reject::Shape))?;
        let (centre, _, inliers, normal, radial) =
            Self::least_squares(&edges.points, fit.centre, radius, false)
                .ok_or(reject(Reject::Shape))?;
        // Residuals and the visible arc of the inliers.
        let n = inliers.len();
        let mut angles: Vec<f64> = Vec::with_capacity(n);
        let mut sum_sq = 0.0;
        for p in &inliers {
            let d = sub(*p, centre);
            sum_sq += (norm(d) - radius).powi(2);
            angles.push(d[1].atan2(d[0]));
        }
        let rms = (sum_sq / n as f64).sqrt();
        angles.sort_by(f64::total_cmp);
        let mut largest_gap = angles[0] + std::f64::consts::TAU - angles[n - 1];
        let mut arc_start = angles[0];
        for w in angles.windows(2) {
            if w[1] - w[0] > largest_gap {
                largest_gap = w[1] - w[0];
                arc_start = w[1];
            }
        }
        let arc = std::f64::consts::TAU - largest_gap;
        // Jᵀ·s for a radial bias growing linearly along the arc (s from −1
        // at its start to 1 at its end): see `uncertainty::partial_fit`.
        let mut tilt = [0.0; 2];
        for &phi in &angles {
            let along = (phi - arc_start).rem_euclid(std::f64::consts::TAU);
            let s = if arc > 0.0 {
                2.0 * along / arc - 1.0
            } else {
                0.0
            };
            tilt = [tilt[0] - s * phi.cos(), tilt[1] - s * phi.sin()];
        }
        if arc < MIN_VISIBLE_ARC_DEG.to_radians() || rms > MAX_EDGE_RMS_MM {
            return Err(reject(Reject::Shape));
        }
        let (_, free_r, _, _, _) =
            Self::least_squares(&edges.points, centre, radius, true).ok_or(reject(Reject::Size))?;
        if ((free_r - radius) / radius).abs() > MAX_FREE_RADIUS_DEVIATION {
            return Err(reject(Reject::Size));
        }
        // The surround along the visible arc is the robot's dark top: the
        // medians beyond and within the inliers' edges (the seed pixel may
        // be a dim edge or vignetted pixel, no measure of the pad).
        let inlier_points = || {
            edges.points.iter().filter(|p| {
                let d = sub(p.bed, centre);
                (norm(d) - radius).abs() <= INLIER_MM
                    && d[0] * p.outward[0] + d[1] * p.outward[1] > 0.0
            })
        };
        let median = |mut v: Vec<f32>| {
            v.sort_by(f32::total_cmp);
            v.get(v.len() / 2).copied()
        };
        let surround_sum = median(inlier_points().map(|p| p.outside_sum).collect());
        let pad_sum = median(inlier_points().map(|p| p.inside_sum).collect());
        let (Some(surround_sum), Some(pad_sum)) = (surround_sum, pad_sum) else {
            return Err(reject(Reject::Contrast));
        };
        if surround_sum.is_nan()
            || pad_sum.is_nan()
            || surround_sum > MAX_SURROUND_TO_PAD_BRIGHTNESS * pad_sum
        {
            return Err(reject(Reject::Contrast));
        }
        let bed = BedPoint::new(centre[0], centre[1]);
        let raw = self
            .camera
            .bed_to_raw(bed)
            .map_err(|_| reject(Reject::Unmappable))?;
        let mm = self
            .camera
            .mm_per_raw_px(raw)
            .map_err(|_| reject(Reject::Unmappable))?;
        if !(raw.u.is_finite() && raw.v.is_finite() && mm.is_finite() && mm > 0.0) {
            return Err(reject(Reject::Unmappable));
        }
        // Nothing of the colour just outside the circle where it is seen.
        let ring_mm = radius + RING_OFFSET_PX * mm;
        let (mut seen, mut coloured) = (0usize, 0usize);
        for k in 0..OUTSIDE_SAMPLES {
            let phi = std::f64::consts::TAU * k as f64 / OUTSIDE_SAMPLES as f64;
            let p = BedPoint::new(
                centre[0] + ring_mm * phi.cos(),
                centre[1] + ring_mm * phi.sin(),
            );
            let Ok(q) = self.camera.bed_to_raw(p) else {
                continue;
            };
            let (iu, iv) = (round_i32(q.u), round_i32(q.v));
            if q.u.is_finite() && q.v.is_finite() && self.inside(iu, iv) {
                seen += 1;
                coloured += usize::from(self.is(colour, iu, iv));
            }
        }
        if seen == 0 || coloured as f64 > MAX_OUTSIDE_COLOUR_FRACTION * seen as f64 {
            return Err(reject(Reject::Shape));
        }
        // The centre's covariance (σ²(JᵀJ)⁻¹, the radial bias, the floors);
        // its larger axis is reported.
        let variance = sum_sq / (n as f64 - 2.0).max(1.0);
        let metric =
            uncertainty::raw_to_bed_metric(self.camera, bed).ok_or(reject(Reject::Unmappable))?;
        let outlier_share = 1.0 - n as f64 / edges.points.len().max(1) as f64;
        let covariance = uncertainty::partial_fit(
            normal,
            [radial, tilt],
            variance,
            outlier_share,
            radius,
            mm,
            metric,
        )
        .ok_or(reject(Reject::Shape))?;
        let sigma_mm = uncertainty::larger_sigma(&covariance.total());
        let area_mm2 = std::f64::consts::PI * radius * radius;
        Ok(Circle {
            colour,
            bed,
            raw,
            sigma_mm,
            sigma_px: sigma_mm / mm,
            covariance,
            radius_px: radius / mm,
            area_mm2,
            area_px: area_mm2 / (mm * mm),
            area_ratio: (free_r / radius).powi(2),
            contrast: edges.contrast_sum / edges.points.len().max(1) as f64,
            levels: Levels::unusable(),
            visible_fraction: (arc / std::f64::consts::TAU).min(1.0),
        })
    }
}

/// Solves the 3×3 system a·x = g (Cramer's rule; `None` when singular).
fn solve3(a: [[f64; 3]; 3], g: [f64; 3]) -> Option<[f64; 3]> {
    let det3 = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let det = det3(a);
    if det.is_nan() || det.abs() <= SINGULAR_DETERMINANT {
        return None;
    }
    Some(std::array::from_fn(|k| {
        let mut m = a;
        for (row, &gi) in m.iter_mut().zip(g.iter()) {
            row[k] = gi;
        }
        det3(m) / det
    }))
}
