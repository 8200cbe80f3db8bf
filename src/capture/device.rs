//! Phone orientation logs in their own axes, turned into CONVENTIONS'
//! world (issue 24; docs/capture.md, "Phone logs", states the rules in
//! CONVENTIONS' words with their sources).
//!
//! Every log gives `R_log`, the rotation from the device's axes to the
//! log's world; the camera's orientation (camera to our world, right-handed,
//! +Y up) is `R_cam = M R_log C`:
//! - `M`, the log's world to ours. Android's rotation vectors
//!   (`SensorManager.getRotationMatrixFromVector`: device to world, the
//!   world east-north-up) and Core Motion's `xArbitraryZVertical` frame
//!   (its z up, its x horizontal) both have z up: `M` maps their x to +x,
//!   their y to -Z and their z (up) to +Y, the rotation of -90 degrees
//!   about x ([`z_up_to_world`]).
//! - `C`, the camera's axes to the device's ([`CameraToDevice`]); device
//!   axes are Android's and Apple's alike: x right, y up the screen, z out
//!   of the screen.
//! - A gyroscope log gives rates, not `R_log`: [`integrate`] turns them
//!   into the device's rotation since the first sample, `Delta(t)`, and the
//!   camera's orientation is `R_cam(t) = S C^-1 Delta(t) C` for the
//!   camera's starting orientation `S` ([`start_from_gravity`], or the
//!   identity).

use glam::{DMat3, DQuat, DVec3};

/// `M` for a world whose z is up and whose y is north (or an arbitrary
/// horizontal direction): x to +x, y to -Z, z to +Y.
pub fn z_up_to_world() -> DQuat {
    DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2)
}

/// How the camera sits in the device: the rotation `C` from camera axes
/// (x right, y up, looking along -Z, on the upright image) to device axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraToDevice {
    /// The rear camera, the photo upright with the device upright: `C = I`
    /// (the photo's x is the device's right, its y the device's top, the
    /// camera looks along the device's -z).
    RearPortrait,
    /// The rear camera with the device turned counter-clockwise (its top
    /// to the left of the photo): the photo's x is the device's -y, its y
    /// the device's x, `C = R_z(-90 deg)`.
    RearLandscapeLeft,
    /// The rear camera with the device turned clockwise (its top to the
    /// right of the photo): `C = R_z(90 deg)`.
    RearLandscapeRight,
    /// The front camera, upright and unmirrored: it looks along the
    /// device's +z, the photo's x is the device's -x, `C = R_y(180 deg)`.
    FrontPortrait,
    /// A rotation given as a quaternion.
    Rotation(DQuat),
}

impl CameraToDevice {
    /// The name `capture.json` gives it, for the fixed ones.
    pub fn parse(name: &str) -> Option<CameraToDevice> {
        Some(match name {
            "rear-portrait" => CameraToDevice::RearPortrait,
            "rear-landscape-left" => CameraToDevice::RearLandscapeLeft,
            "rear-landscape-right" => CameraToDevice::RearLandscapeRight,
            "front-portrait" => CameraToDevice::FrontPortrait,
            _ => return None,
        })
    }

    /// `C`.
    pub fn rotation(self) -> DQuat {
        use std::f64::consts::{FRAC_PI_2, PI};
        match self {
            CameraToDevice::RearPortrait => DQuat::IDENTITY,
            CameraToDevice::RearLandscapeLeft => DQuat::from_rotation_z(-FRAC_PI_2),
            CameraToDevice::RearLandscapeRight => DQuat::from_rotation_z(FRAC_PI_2),
            CameraToDevice::FrontPortrait => DQuat::from_rotation_y(PI),
            CameraToDevice::Rotation(q) => q,
        }
    }
}

/// `R_cam = M R_log C` for a log whose world has z up.
pub fn camera_from_z_up_log(r_log: DQuat, c: CameraToDevice) -> DQuat {
    (z_up_to_world() * r_log * c.rotation()).normalize()
}

/// The mean rate over the samples at or before `times[0] + still_s`: the
/// gyroscope's bias, and how many samples it averages (the integrated
/// log's errors depend on it:
/// [`crate::capture::refine::correlation::PriorCorrelation::random_walk`]),
/// or `None` with fewer than two samples there.
pub fn bias(times: &[f64], rates: &[DVec3], still_s: f64) -> Option<(DVec3, usize)> {
    let end = times.first()? + still_s;
    let n = times.iter().take_while(|&&t| t <= end).count();
    (n >= 2).then(|| (rates[..n].iter().sum::<DVec3>() / n as f64, n))
}

/// The device's rotation since the first sample at every sample,
/// `Delta(t_k)` (device axes at the start to device axes at `t_k`, so a
/// device-space vector `v` at `t_k` is `Delta v` in the starting axes):
/// each step turns by the mean of its two end rates, less `bias`, over its
/// interval, `Delta_{k+1} = Delta_k exp((w_k + w_{k+1}) / 2 dt)` (the
/// trapezoid rule on body rates). Its error per step is of order `dt^3`
/// times the rate's second derivative and the rate times its first
/// (coning), so about `dt^2` over a capture: for a phone at 100 Hz turning
/// at a steady rate it is exact, and a rate that changes over a tenth of
/// a second costs well under a thousandth of a degree.
pub fn integrate(times: &[f64], rates: &[DVec3], bias: DVec3) -> Vec<DQuat> {
    let mut out = Vec::with_capacity(times.len());
    let mut q = DQuat::IDENTITY;
    out.push(q);
    for k in 1..times.len() {
        let dt = times[k] - times[k - 1];
        let w = 0.5 * (rates[k - 1] + rates[k]) - bias;
        q = (q * DQuat::from_scaled_axis(w * dt)).normalize();
        out.push(q);
    }
    out
}

/// The camera's starting orientation `S` from the up direction measured
/// in device axes (`up_device`, gravity's reaction as an accelerometer at
/// rest reads it with Android's sign): the tilt puts the device's up on
/// +Y, and the yaw turns the camera's view direction, projected onto the
/// horizontal, to -Z (a gyroscope knows no north, so the world's yaw is
/// this choice). `None` when the camera looks straight up or down (within
/// a degree), where the view has no horizontal direction.
pub fn start_from_gravity(up_device: DVec3, c: CameraToDevice) -> Option<DQuat> {
    let up = (c.rotation().inverse() * up_device).normalize();
    let view = DVec3::NEG_Z;
    let flat = view - up * view.dot(up);
    if flat.length() < 1f64.to_radians().sin() {
        return None;
    }
    // The world's axes in camera coordinates: Y up, -Z the flat view.
    let y = up;
    let z = -flat.normalize();
    let x = y.cross(z);
    // S maps camera to world: its rows are the world axes in camera
    // coordinates.
    let s = DMat3::from_cols(x, y, z).transpose();
    Some(DQuat::from_mat3(&s).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-12
    }

    /// The fixtures, derived by hand: a device flat, screen up,
    /// top north (Android's rotation vector the identity) has its rear
    /// camera looking down, the photo's top north (-Z); turned 90 degrees
    /// counter-clockwise seen from above (top to the west), the photo's
    /// top is west (-X); held upright facing north (turned +90 degrees
    /// about the east axis), the camera looks north (-Z).
    #[test]
    fn android_fixtures_by_hand() {
        let c = CameraToDevice::RearPortrait;
        let flat = camera_from_z_up_log(DQuat::IDENTITY, c);
        assert!(close(flat * DVec3::NEG_Z, DVec3::NEG_Y));
        assert!(close(flat * DVec3::Y, DVec3::NEG_Z));
        // Counter-clockwise seen from above: +90 degrees about up (z).
        let west = camera_from_z_up_log(DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2), c);
        assert!(close(west * DVec3::Y, DVec3::NEG_X), "{}", west * DVec3::Y);
        // Upright facing north: the device's -z (the camera's view) turns
        // from down to north, a turn of +90 degrees about east (x).
        let upright = camera_from_z_up_log(DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2), c);
        assert!(
            close(upright * DVec3::NEG_Z, DVec3::NEG_Z),
            "{}",
            upright * DVec3::NEG_Z
        );
        assert!(close(upright * DVec3::Y, DVec3::Y));
    }

    /// Landscape left: the photo's x is the device's -y and its top the
    /// device's right (+x), the view still the device's -z; the front
    /// camera looks out of the screen (+z) with the photo's x to the
    /// device's left.
    #[test]
    fn camera_to_device_on_paper() {
        let left = CameraToDevice::RearLandscapeLeft.rotation();
        assert!(close(left * DVec3::X, DVec3::NEG_Y));
        assert!(close(left * DVec3::Y, DVec3::X));
        assert!(close(left * DVec3::NEG_Z, DVec3::NEG_Z));
        let front = CameraToDevice::FrontPortrait.rotation();
        assert!(close(front * DVec3::NEG_Z, DVec3::Z));
        assert!(close(front * DVec3::Y, DVec3::Y));
        assert!(close(front * DVec3::X, DVec3::NEG_X));
    }

    /// A device starting upright (identity) turning at pi/2 rad/s about its
    /// own +y for one second (100 Hz) ends looking along -X; a steady
    /// turn is integrated exactly, and a bias is removed.
    #[test]
    fn a_steady_gyroscope_turn_by_hand() {
        let times: Vec<f64> = (0..=100).map(|k| k as f64 / 100.0).collect();
        let bias_rate = DVec3::new(0.01, -0.02, 0.005);
        let rates: Vec<DVec3> = times
            .iter()
            .map(|_| DVec3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0) + bias_rate)
            .collect();
        let d = integrate(&times, &rates, bias_rate);
        let c = CameraToDevice::RearPortrait;
        let cam = DQuat::IDENTITY * c.rotation().inverse() * d[100] * c.rotation();
        assert!(
            close(cam * DVec3::NEG_Z, DVec3::NEG_X),
            "{}",
            cam * DVec3::NEG_Z
        );
        let still: Vec<DVec3> = vec![bias_rate; 50];
        let (b, n) = bias(&times[..50], &still, 0.3).unwrap();
        assert!(close(b, bias_rate));
        // The samples at 0, 0.01, ..., 0.30 s.
        assert_eq!(n, 31);
    }

    /// Gravity: a device upright (up along its +y) with its rear camera
    /// level starts as the identity; lying flat screen up (up along +z),
    /// the camera looks straight down and has no yaw to choose; tilted
    /// back 30 degrees (up in device axes (0, cos 30, sin 30)), the camera
    /// looks 30 degrees down towards -Z.
    #[test]
    fn gravity_gives_the_tilt_and_the_yaw_by_hand() {
        let c = CameraToDevice::RearPortrait;
        let s = start_from_gravity(DVec3::Y * 9.81, c).unwrap();
        assert!((s.dot(DQuat::IDENTITY)).abs() > 1.0 - 1e-12);
        assert!(start_from_gravity(DVec3::Z, c).is_none());
        let t = 30f64.to_radians();
        let s = start_from_gravity(DVec3::new(0.0, t.cos(), t.sin()), c).unwrap();
        let view = s * DVec3::NEG_Z;
        assert!(close(view, DVec3::new(0.0, -t.sin(), -t.cos())), "{view}");
    }
}
