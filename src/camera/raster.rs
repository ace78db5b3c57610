//! Triangle rasterization into a [`Frame`]: near-plane clipping, pinhole projection, z-buffer on 1/z and
//! perspective-correct shading, sampling at pixel centres (integer coordinates, OpenCV's convention).

use super::frame::{Frame, BACKGROUND};
use super::model::Intrinsics;
use super::undo::Undo;

/// Nothing closer than this to the eye is drawn (metres). An instrument passing the lens is clipped here.
pub(crate) const NEAR_M: f32 = 0.001;

/// A triangle corner in an eye's frame (x right, y down, z forward; metres) with its shading intensity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EyeVertex {
    pub p: [f32; 3],
    pub intensity: f32,
}

impl EyeVertex {
    fn lerp(a: &EyeVertex, b: &EyeVertex, t: f32) -> EyeVertex {
        EyeVertex {
            p: [0, 1, 2].map(|k| a.p[k] + t * (b.p[k] - a.p[k])),
            intensity: a.intensity + t * (b.intensity - a.intensity),
        }
    }
}

/// A projected corner: pixel position, 1/z and intensity/z (both linear in screen space).
#[derive(Debug, Clone, Copy)]
struct ScreenVertex {
    x: f64,
    y: f64,
    w: f64,
    iw: f64,
}

/// Which fragment a pixel keeps. A frame drawn in list order keeps, per pixel, the nearest fragment
/// (largest 1/z as `f32`) and of equally near ones the first drawn: the shape earliest in the list, and
/// of one shape its earliest triangle. Each fragment's values depend only on its triangle, so drawing
/// some shapes out of list order gives the same frame if ties are settled by list position instead.
#[derive(Debug)]
pub(crate) enum DepthTest<'a> {
    /// Shapes are drawn in list order: a fragment wins only if nearer.
    InOrder,
    /// Shapes later in the list may already be drawn: a fragment also wins if as near and its shape
    /// comes earlier in the list than the pixel's (never over nothing drawn, [`BACKGROUND`]). Each
    /// row's span is saved into the `Undo` before it is written.
    OutOfOrder(&'a mut Undo),
}

/// Draws one triangle of colour `albedo_bgr` (0–255, before shading), tagging its pixels with `shape`.
pub(crate) fn draw_triangle(
    frame: &mut Frame,
    k: &Intrinsics,
    tri: &[EyeVertex; 3],
    albedo_bgr: [f32; 3],
    shape: u32,
    test: &mut DepthTest<'_>,
) {
    let mut fill = |frame: &mut Frame, v: [ScreenVertex; 3]| match test {
        DepthTest::InOrder => fill::<false>(frame, v, albedo_bgr, shape, None),
        DepthTest::OutOfOrder(undo) => fill::<true>(frame, v, albedo_bgr, shape, Some(undo)),
    };
    if tri.iter().all(|v| v.p[2] >= NEAR_M) {
        fill(frame, tri.map(|v| project(k, &v)));
        return;
    }
    if tri.iter().all(|v| v.p[2] < NEAR_M) {
        return;
    }
    // Sutherland–Hodgman against z = NEAR_M: a triangle becomes a triangle or a quad.
    let mut polygon: [Option<EyeVertex>; 4] = [None; 4];
    let mut n = 0;
    for i in 0..3 {
        let (a, b) = (&tri[i], &tri[(i + 1) % 3]);
        let (a_in, b_in) = (a.p[2] >= NEAR_M, b.p[2] >= NEAR_M);
        if a_in {
            polygon[n] = Some(*a);
            n += 1;
        }
        if a_in != b_in {
            let t = (NEAR_M - a.p[2]) / (b.p[2] - a.p[2]);
            let mut v = EyeVertex::lerp(a, b, t);
            v.p[2] = NEAR_M;
            polygon[n] = Some(v);
            n += 1;
        }
    }
    let vertices: Vec<ScreenVertex> = polygon[..n]
        .iter()
        .flatten()
        .map(|v| project(k, v))
        .collect();
    for i in 1..vertices.len() - 1 {
        fill(frame, [vertices[0], vertices[i], vertices[i + 1]]);
    }
}

fn project(k: &Intrinsics, v: &EyeVertex) -> ScreenVertex {
    let z = f64::from(v.p[2]);
    let w = 1.0 / z;
    ScreenVertex {
        x: k.fx * f64::from(v.p[0]) * w + k.cx,
        y: k.fy * f64::from(v.p[1]) * w + k.cy,
        w,
        iw: f64::from(v.intensity) * w,
    }
}

/// Scan-converts a projected triangle: per row, the span where all three edge functions are ≥ 0.
/// `OUT_OF_ORDER` is [`DepthTest::OutOfOrder`], whose `Undo` is given.
fn fill<const OUT_OF_ORDER: bool>(
    frame: &mut Frame,
    v: [ScreenVertex; 3],
    albedo_bgr: [f32; 3],
    shape: u32,
    mut undo: Option<&mut Undo>,
) {
    let area2 = (v[1].x - v[0].x) * (v[2].y - v[0].y) - (v[2].x - v[0].x) * (v[1].y - v[0].y);
    if !area2.is_finite() || area2.abs() < 1e-12 {
        return;
    }
    let sign = area2.signum();
    let (width, height) = (frame.width as i64, frame.height as i64);
    let y_min = ceil_i64(v.iter().map(|p| p.y).fold(f64::INFINITY, f64::min)).max(0);
    let y_max = floor_i64(v.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max)).min(height - 1);
    if y_min > y_max {
        return;
    }
    // Edge i → j as E(x, y) = a x + b y + c, oriented so the inside is E ≥ 0.
    let edges = [(0, 1), (1, 2), (2, 0)].map(|(i, j)| {
        let (p, q) = (v[i], v[j]);
        let a = -(q.y - p.y) * sign;
        let b = (q.x - p.x) * sign;
        (a, b, -(a * p.x + b * p.y))
    });
    // Plane gradients of w = 1/z and iw = I/z over the screen.
    let gradient = |f: [f64; 3]| {
        let dx = ((f[1] - f[0]) * (v[2].y - v[0].y) - (f[2] - f[0]) * (v[1].y - v[0].y)) / area2;
        let dy = ((f[2] - f[0]) * (v[1].x - v[0].x) - (f[1] - f[0]) * (v[2].x - v[0].x)) / area2;
        (dx, dy, f[0] - dx * v[0].x - dy * v[0].y)
    };
    let (w_dx, w_dy, w_c) = gradient([v[0].w, v[1].w, v[2].w]);
    let (i_dx, i_dy, i_c) = gradient([v[0].iw, v[1].iw, v[2].iw]);
    let row_len = frame.width as usize;
    for y in y_min..=y_max {
        let yf = y as f64;
        let (mut lo, mut hi) = (0.0_f64, (width - 1) as f64);
        for &(a, b, c) in &edges {
            let r = b * yf + c;
            if a > 0.0 {
                lo = lo.max(-r / a);
            } else if a < 0.0 {
                hi = hi.min(-r / a);
            } else if r < 0.0 {
                hi = -1.0;
            }
        }
        let (x_lo, x_hi) = (ceil_i64(lo), floor_i64(hi));
        if x_lo > x_hi {
            continue;
        }
        if let Some(undo) = undo.as_deref_mut() {
            undo.save(frame, y as usize, x_lo as u32, x_hi as u32);
        }
        let (start, end) = (
            y as usize * row_len + x_lo as usize,
            y as usize * row_len + x_hi as usize + 1,
        );
        let mut w = w_dx * x_lo as f64 + w_dy * yf + w_c;
        let mut iw = i_dx * x_lo as f64 + i_dy * yf + i_c;
        // The span's slices, zipped: no bounds check per pixel.
        let span = frame.inv_depth[start..end]
            .iter_mut()
            .zip(&mut frame.shape_index[start..end])
            .zip(frame.bgr[3 * start..3 * end].chunks_exact_mut(3));
        for ((depth, index), px) in span {
            let wf = w as f32;
            let wins = if OUT_OF_ORDER {
                wf > *depth || (wf == *depth && shape < *index && *index != BACKGROUND)
            } else {
                wf > *depth
            };
            if wins {
                *depth = wf;
                *index = shape;
                let intensity = (iw / w) as f32;
                for c in 0..3 {
                    px[c] = round_to_u8(albedo_bgr[c] * intensity);
                }
            }
            w += w_dx;
            iw += i_dx;
        }
    }
}

/// `x.round().clamp(0.0, 255.0) as u8` for every `f32` (NaN → 0), without the `roundf` call that
/// `f32::round` costs on baseline x86-64 (a fifth of the render time) and without branches: truncate
/// (`as u8` saturates, NaN → 0), then add one if the fraction, which `x - trunc(x)` gives exactly, is at
/// least one half (ties away from zero, as `round`).
fn round_to_u8(x: f32) -> u8 {
    let t = x as u8;
    t.saturating_add(u8::from(x - f32::from(t) >= 0.5))
}

/// Below this magnitude an `f64` truncated to `i64` and back is exact (2^52).
const EXACT_I64: f64 = 4_503_599_627_370_496.0;

/// `x.ceil() as i64` for every `f64`, without the `ceil` call baseline x86-64 makes (no SSE4.1).
fn ceil_i64(x: f64) -> i64 {
    if x.abs() < EXACT_I64 {
        let t = x as i64;
        t + i64::from((t as f64) < x)
    } else {
        x.ceil() as i64
    }
}

/// `x.floor() as i64` for every `f64`, without the `floor` call.
fn floor_i64(x: f64) -> i64 {
    if x.abs() < EXACT_I64 {
        let t = x as i64;
        t - i64::from((t as f64) > x)
    } else {
        x.floor() as i64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_to_u8_is_round_then_clamp_exactly() {
        let reference = |x: f32| x.round().clamp(0.0, 255.0) as u8;
        let mut values = vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            0.0,
            f32::MIN_POSITIVE,
            1e-40,
            254.5,
            255.0,
            255.5,
            1e9,
            -0.5,
            -0.7,
            -300.0,
        ];
        // Every value within 64 ulps of each half-way point and each integer from -1 to 256.
        for k in -2..=513 {
            let centre = k as f32 / 2.0;
            let mut up = centre;
            let mut down = centre;
            for _ in 0..64 {
                values.push(up);
                values.push(down);
                up = f32::from_bits(if up >= 0.0 {
                    up.to_bits() + 1
                } else {
                    up.to_bits() - 1
                });
                down = if down > 0.0 {
                    f32::from_bits(down.to_bits() - 1)
                } else {
                    -f32::from_bits((-down).to_bits() + 1)
                };
            }
        }
        // And a dense sweep of the range the shading produces.
        values.extend((0..2_600_000).map(|i| i as f32 * 1e-4));
        for x in values {
            assert_eq!(
                round_to_u8(x),
                reference(x),
                "x = {x:e} ({:#x})",
                x.to_bits()
            );
        }
    }

    #[test]
    fn ceil_and_floor_to_i64_are_the_library_ones_exactly() {
        let mut values = vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            EXACT_I64,
            -EXACT_I64,
            EXACT_I64 - 0.5,
            -EXACT_I64 + 0.5,
            1e300,
            -1e300,
            9.3e18,
            -9.3e18,
        ];
        // Near every integer and half of the image range and beyond, to the last bit.
        for k in -4000..=4000 {
            let centre = k as f64 / 2.0;
            values.push(centre);
            for ulps in 1..4u64 {
                values.push(f64::from_bits(centre.to_bits().wrapping_add(ulps)));
                values.push(f64::from_bits(centre.to_bits().wrapping_sub(ulps)));
            }
        }
        values.extend((0..1_000_000).map(|i| (i as f64 - 500_000.0) * 0.001_7));
        for x in values {
            assert_eq!(ceil_i64(x), x.ceil() as i64, "ceil {x:e}");
            assert_eq!(floor_i64(x), x.floor() as i64, "floor {x:e}");
        }
    }

    const K: Intrinsics = Intrinsics {
        width: 64,
        height: 48,
        fx: 100.0,
        fy: 100.0,
        cx: 31.5,
        cy: 23.5,
    };

    fn vertex(x: f32, y: f32, z: f32) -> EyeVertex {
        EyeVertex {
            p: [x, y, z],
            intensity: 1.0,
        }
    }

    #[test]
    fn nearer_triangle_wins_whatever_the_order() {
        let far = [
            vertex(-1.0, -1.0, 1.0),
            vertex(1.0, -1.0, 1.0),
            vertex(0.0, 1.0, 1.0),
        ];
        let near = [
            vertex(-0.1, -0.1, 0.5),
            vertex(0.1, -0.1, 0.5),
            vertex(0.0, 0.1, 0.5),
        ];
        for order in [[&far, &near], [&near, &far]] {
            let mut frame = Frame::new(64, 48, [0, 0, 0]);
            draw_triangle(
                &mut frame,
                &K,
                order[0],
                [10.0, 20.0, 30.0],
                if order[0] == &far { 0 } else { 1 },
                &mut DepthTest::InOrder,
            );
            draw_triangle(
                &mut frame,
                &K,
                order[1],
                [10.0, 20.0, 30.0],
                if order[1] == &far { 0 } else { 1 },
                &mut DepthTest::InOrder,
            );
            // The principal point sees the near triangle at z = 0.5.
            assert_eq!(frame.shape_index[23 * 64 + 32], 1);
            assert!((frame.depth_m(32, 23) - 0.5).abs() < 1e-6);
            assert_eq!(frame.pixel_bgr(32, 23), [10, 20, 30]);
        }
    }

    #[test]
    fn depth_is_perspective_correct_on_a_slanted_plane() {
        // The plane z = 1 + y (y down): a pixel row v sees y/z = (v − cy)/fy, so z = 1 / (1 − (v − cy)/fy).
        let tri = [
            vertex(-2.0, -0.5, 0.5),
            vertex(2.0, -0.5, 0.5),
            vertex(0.0, 0.5, 1.5),
        ];
        let mut frame = Frame::new(64, 48, [0, 0, 0]);
        draw_triangle(&mut frame, &K, &tri, [255.0; 3], 0, &mut DepthTest::InOrder);
        for v in [20u32, 23, 30] {
            let expected = 1.0 / (1.0 - (f64::from(v) - K.cy) / K.fy);
            assert!(
                (f64::from(frame.depth_m(32, v)) - expected).abs() < 1e-5,
                "row {v}"
            );
        }
    }

    #[test]
    fn triangle_through_the_near_plane_is_clipped_not_dropped() {
        let tri = [
            vertex(-0.1, 0.0, -0.5),
            vertex(0.1, 0.0, -0.5),
            vertex(0.0, 0.05, 0.5),
        ];
        let mut frame = Frame::new(64, 48, [0, 0, 0]);
        draw_triangle(&mut frame, &K, &tri, [255.0; 3], 7, &mut DepthTest::InOrder);
        assert!(frame.visible_pixels(7) > 0);
        let behind = [
            vertex(-1.0, 0.0, -0.5),
            vertex(1.0, 0.0, -0.5),
            vertex(0.0, 1.0, -0.2),
        ];
        let mut empty = Frame::new(64, 48, [0, 0, 0]);
        draw_triangle(
            &mut empty,
            &K,
            &behind,
            [255.0; 3],
            7,
            &mut DepthTest::InOrder,
        );
        assert_eq!(empty.visible_pixels(7), 0);
    }
}
