//! The photograph behind the object: resized, when the render's size
//! differs from the photo's, bilinearly in linear light.

use crate::envmap::Rgb;

/// `pixels` (`width x height`, row-major) resampled to `to_width x
/// to_height`: each output pixel centre maps to the source point with the
/// same relative position, read bilinearly with edges clamped. The same
/// size gives the pixels back unchanged.
pub fn resize(
    pixels: &[Rgb],
    (width, height): (usize, usize),
    (to_width, to_height): (usize, usize),
) -> Vec<Rgb> {
    if (width, height) == (to_width, to_height) {
        return pixels.to_vec();
    }
    let sx = width as f64 / to_width as f64;
    let sy = height as f64 / to_height as f64;
    let axis = |o: usize, scale: f64, n: usize| {
        let s = ((o as f64 + 0.5) * scale - 0.5).clamp(0.0, (n - 1) as f64);
        let i = (s.floor() as usize).min(n - 1);
        (i, (i + 1).min(n - 1), s - i as f64)
    };
    let mut out = Vec::with_capacity(to_width * to_height);
    for y in 0..to_height {
        let (y0, y1, fy) = axis(y, sy, height);
        for x in 0..to_width {
            let (x0, x1, fx) = axis(x, sx, width);
            let p = |i: usize, j: usize| pixels[j * width + i];
            let (a, b, c, d) = (p(x0, y0), p(x1, y0), p(x0, y1), p(x1, y1));
            out.push(std::array::from_fn(|k| {
                let top = f64::from(a[k]) * (1.0 - fx) + f64::from(b[k]) * fx;
                let bottom = f64::from(c[k]) * (1.0 - fx) + f64::from(d[k]) * fx;
                (top * (1.0 - fy) + bottom * fy) as f32
            }));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halving_averages_and_doubling_interpolates() {
        // 4 x 1 ramp 0, 1, 2, 3 halved: centres at source 0.5 and 2.5.
        let ramp: Vec<Rgb> = (0..4).map(|i| [i as f32; 3]).collect();
        let half = resize(&ramp, (4, 1), (2, 1));
        assert_eq!(half, vec![[0.5; 3], [2.5; 3]]);
        // 2 x 1 doubled: centres at -0.25 (clamped to 0), 0.25, 0.75, 1.25.
        let two = vec![[0.0; 3], [1.0; 3]];
        let double = resize(&two, (2, 1), (4, 1));
        assert_eq!(double, vec![[0.0; 3], [0.25; 3], [0.75; 3], [1.0; 3]]);
        assert_eq!(resize(&two, (2, 1), (2, 1)), two);
    }
}
