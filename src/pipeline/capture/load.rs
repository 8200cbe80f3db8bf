//! A capture folder read and checked before anything is written: the
//! frames, their sizes and exposures, the IMU log and each frame's place
//! in it, the response.

use super::*;

/// A capture set read and checked.
pub struct LoadedCapture {
    /// The camera.
    pub camera: Camera,
    /// Frame paths as listed (relative).
    pub files: Vec<String>,
    /// Frames.
    pub frames: Vec<Frame>,
    /// `ln` of exposure x gain.
    pub ln_t: Vec<f64>,
    /// IMU orientation at each frame: the slerp of the two samples around
    /// its time, as CONVENTIONS section 6 defines it. Placement without
    /// refinement uses it, a frame refinement cannot match keeps it, and
    /// the report gives it as `q_imu`.
    pub q_imu: Vec<DQuat>,
    /// The same, smoothed around the frame's time
    /// ([`ImuLog::smoothed_at`]): refinement's IMU terms, where the raw
    /// log's white noise would otherwise pass into the world frame of every
    /// matched set. A log integrated from a gyroscope's rates has no white
    /// noise, and its priors are the slerp (see [`LoadedCapture::place`]).
    pub q_prior: Vec<DQuat>,
    /// The log samples each `q_prior` averages, with their weights
    /// ([`ImuLog::smoothed_weights`]).
    pub prior_weights: Vec<Vec<(usize, f64)>>,
    /// Each frame's IMU time (its stamp plus the clock offset) in seconds
    /// since the IMU log's first sample: the
    /// origin of refinement's drift model, where the IMU's world is the
    /// log's, so that a clock that starts at a phone's uptime or the Unix
    /// epoch changes nothing.
    pub times: Vec<f64>,
    /// Each frame's time stamp as `capture.json` gives it, seconds.
    pub stamps: Vec<f64>,
    /// The clock offset the frames are placed at ([`LoadedCapture::place`]).
    pub time_offset_s: f64,
    /// The orientation log and its path (`None` for a panoramic head).
    pub log: Option<(ImuLog, PathBuf)>,
    /// For a log integrated from a gyroscope's rates, how many samples its
    /// bias averages: its errors are a random walk from its start less
    /// that mean ([`crate::capture::refine::Priors::Gyroscope`]).
    pub integrated: Option<usize>,
    /// A gyroscope's accelerometer log, when `capture.json` names one.
    pub accelerometer: Option<Accelerometer>,
    /// Each frame's up in camera axes from the accelerometer at its IMU
    /// time ([`Accelerometer::up_at`]), for the solve's gravity terms:
    /// empty without an accelerometer.
    pub ups: Vec<Option<DVec3>>,
    /// Each frame's path, as joined to the folder.
    pub frame_paths: Vec<PathBuf>,
    /// The lens's vignetting as `capture.json` gives it: the polynomial, or
    /// none while a flat field waits for a response
    /// ([`LoadedCapture::vignetting_for`]).
    pub vignetting: Vignetting,
    /// The flat field's codes, when `capture.json` names one.
    pub flat_field: Option<Frame>,
    /// The largest `pose_sigma_deg` of a head capture (`None` with an IMU
    /// log).
    pub pose_sigma_deg: Option<f64>,
    /// The response named by the capture, if any.
    pub response: Option<PathBuf>,
    /// Every file the capture set names, as joined to its folder:
    /// `capture.json`, the log, the frames and the response.
    pub files_read: Vec<PathBuf>,
    /// Which codes are clipped, measured from the frames.
    pub clip: ClipMeasure,
    /// Per frame and channel, the sensor noise in codes, measured on the
    /// frame when first asked for ([`LoadedCapture::noise`]).
    noise: std::sync::OnceLock<Vec<[f64; 3]>>,
}

impl LoadedCapture {
    /// Per frame and channel, the sensor noise in codes
    /// ([`crate::capture::noise`]): measured on first use, since a merge
    /// with a known response and no refinement never needs it.
    pub fn noise(&self) -> &[[f64; 3]] {
        self.noise.get_or_init(|| {
            use rayon::prelude::*;
            self.frames
                .par_iter()
                .map(|f| frame_noise(f, &self.clip.clip))
                .collect()
        })
    }
}

impl LoadedCapture {
    /// The vignetting to divide out under `response`: the polynomial as
    /// given, or the flat field linearised through `response`.
    pub fn vignetting_for(
        &self,
        response: &InverseResponse,
        capture: &Path,
    ) -> Result<Vignetting, CaptureJobError> {
        match &self.flat_field {
            None => Ok(self.vignetting.clone()),
            Some(f) => Vignetting::from_flat_field(f, &self.camera, response, &self.clip.clip)
                .map_err(|e| {
                    frame_err(
                        &capture.join("capture.json"),
                        format!("camera.flat_field: {e}"),
                    )
                    .into()
                }),
        }
    }
}

/// Reads and checks a capture set (CONVENTIONS section 6), its files
/// inside its folder ([`OutsidePaths::Refuse`]); warnings go to `report`.
pub fn load_capture(dir: &Path, report: &dyn JobReport) -> Result<LoadedCapture, CaptureJobError> {
    load_capture_with(dir, OutsidePaths::Refuse, report)
}

/// [`load_capture`] with files outside the folder refused or allowed as
/// `outside` says. Every step is linear in the frames (each frame is
/// read, checked and placed once, by a binary search in the log), with
/// a progress stage counting them.
pub fn load_capture_with(
    dir: &Path,
    outside: OutsidePaths,
    report: &dyn JobReport,
) -> Result<LoadedCapture, CaptureJobError> {
    let json_path = dir.join("capture.json");
    let text = read_text(
        &json_path,
        CAPTURE_JSON_MAX_BYTES,
        "a capture.json of up to 100,000 frames",
    )?;
    let mut root = capture_json_value(&json_path, &text)?;
    drop(text);
    let inside = |key: &str, file: &str| resolve_in_folder(dir, &json_path, key, file, outside);
    let focal_note = if camera_lacks_focal(&root) {
        focal_from_exif(&mut root, &json_path, &inside)?
    } else {
        None
    };
    if let Some(note) = &focal_note {
        report.warn(note);
    }
    let spec = parse_capture_value(&json_path, &root)?;
    drop(root);
    let (imu_path, accel_path) = match &spec.orientation {
        Orientation::Imu(src) => (
            Some(inside("imu", &src.file)?),
            src.accelerometer
                .as_ref()
                .map(|(f, _)| inside("accelerometer", f))
                .transpose()?,
        ),
        Orientation::Head => (None, None),
    };
    let frame_paths: Vec<PathBuf> = spec
        .frames
        .iter()
        .enumerate()
        .map(|(k, f)| inside(&format!("frames[{k}].file"), &f.file))
        .collect::<Result<_, _>>()?;
    let response = spec
        .response
        .as_deref()
        .map(|r| inside("response", r))
        .transpose()?;
    let camera_size = (spec.camera.width, spec.camera.height);
    let (vignetting, flat_field_path) = match &spec.vignetting {
        VignettingSpec::None => (Vignetting::None, None),
        VignettingSpec::Polynomial(v) => (v.clone(), None),
        VignettingSpec::FlatField(file) => {
            (Vignetting::None, Some(inside("camera.flat_field", file)?))
        }
    };
    let flat_field = flat_field_path
        .as_ref()
        .map(|path| {
            read_frame(path, Some(camera_size), |w, h| {
                format!(
                    "{w}x{h} differs from the camera's {}x{} in {} (a flat field is taken through the same camera)",
                    camera_size.0,
                    camera_size.1,
                    json_path.display()
                )
            })
            .map(|(f, _)| f)
        })
        .transpose()?;
    let (log, integrated) = match (&spec.orientation, &imu_path) {
        (Orientation::Imu(src), Some(imu_path)) => {
            let accel = accel_path
                .as_deref()
                .zip(src.accelerometer.as_ref().map(|(_, f)| *f));
            let (log, still, acc) = read_log(src, imu_path, accel, report)?;
            (Some(log), (still, acc))
        }
        _ => (None, (None, None)),
    };
    let (integrated, accelerometer) = integrated;
    let mut frames = Vec::with_capacity(spec.frames.len());
    let mut times = Vec::new();
    let mut isos = Vec::new();
    let mut q_imu = Vec::new();
    let mut q_prior = Vec::new();
    let mut prior_weights = Vec::new();
    let mut first_model: Option<(String, PathBuf)> = None;
    report.stage_started("load", spec.frames.len() as u64, "frames");
    for (fs, path) in spec.frames.iter().zip(&frame_paths) {
        let path = path.clone();
        // The size from the header, before decoding: a frame that claims
        // 16384 x 16384 costs nothing.
        let (frame, exif) = read_frame(&path, Some(camera_size), |w, h| {
            format!(
                "{w}x{h} differs from the camera's {}x{} in {}",
                camera_size.0,
                camera_size.1,
                json_path.display()
            )
        })?;
        match (&first_model, &exif.camera) {
            (None, Some(m)) => first_model = Some((m.clone(), path.clone())),
            (Some((first, first_path)), Some(m)) if first != m => {
                return Err(frame_err(
                    &path,
                    format!(
                        "taken by a \"{m}\", {} by a \"{first}\" (EXIF Make and Model): a capture is one camera's",
                        first_path.display()
                    ),
                )
                .into())
            }
            _ => {}
        }
        let t = fs.exposure_s.or(exif.exposure_s).ok_or_else(|| {
            frame_err(
                &path,
                format!(
                    "no exposure time: no exposure_s in {} and no ExposureTime in the EXIF",
                    json_path.display()
                ),
            )
        })?;
        match (&log, fs.pose) {
            (Some(_), _) => {}
            (_, Some(pose)) => {
                // Frames of one head setting (a bracket) share its error
                // entirely: one "sample", the first frame of that setting.
                let q = pose.rotation();
                let k = spec
                    .frames
                    .iter()
                    .position(|f| {
                        f.pose.map(|p| (p.yaw_deg, p.pitch_deg, p.roll_deg))
                            == Some((pose.yaw_deg, pose.pitch_deg, pose.roll_deg))
                    })
                    .unwrap_or(q_imu.len());
                q_prior.push(q);
                prior_weights.push(vec![(k, 1.0)]);
                q_imu.push(q);
            }
            _ => {
                return Err(frame_err(
                    &path,
                    format!("no IMU log and no head pose in {}", json_path.display()),
                )
                .into())
            }
        }
        times.push(t);
        isos.push(fs.iso.or(exif.iso));
        frames.push(frame);
        report.advance(1);
    }
    report.output_finished();
    // ISO is a gain relative to the first frame's, when every frame has one.
    let gains: Vec<f64> = match isos.iter().copied().collect::<Option<Vec<f64>>>() {
        Some(v) => v.iter().map(|iso| iso / v[0]).collect(),
        None => {
            if isos.iter().any(Option::is_some) {
                report.warn(&format!(
                    "{}: only some frames have an ISO; ISO is ignored",
                    json_path.display()
                ));
            }
            vec![1.0; frames.len()]
        }
    };
    let ln_t = times
        .iter()
        .zip(&gains)
        .map(|(t, g)| (t * g).ln())
        .collect();
    let clip = Clip::measure(&frames.iter().collect::<Vec<_>>());
    if let (Some(f), Some(path)) = (&flat_field, &flat_field_path) {
        Vignetting::check_flat_field(f, &spec.camera, &clip.clip).map_err(|e| {
            frame_err(
                path,
                format!("{e} (camera.flat_field in {})", json_path.display()),
            )
        })?;
    }
    let frame_paths_kept = frame_paths.clone();
    let files_read = std::iter::once(json_path.clone())
        .chain(imu_path.clone())
        .chain(accel_path)
        .chain(frame_paths)
        .chain(response.clone())
        .chain(flat_field_path)
        .collect();
    let pose_sigma_deg = spec
        .frames
        .iter()
        .filter_map(|f| f.pose.map(|p| p.sigma_deg))
        .fold(None, |m: Option<f64>, s| Some(m.map_or(s, |m| m.max(s))));
    let time_offset_s = match &spec.orientation {
        Orientation::Imu(src) => src.time_offset_s,
        Orientation::Head => 0.0,
    };
    let mut cap = LoadedCapture {
        camera: spec.camera,
        files: spec.frames.iter().map(|f| f.file.clone()).collect(),
        frames,
        ln_t,
        q_imu,
        q_prior,
        prior_weights,
        // A head does not drift: no time model.
        times: vec![0.0; spec.frames.len()],
        stamps: spec.frames.iter().map(|f| f.t).collect(),
        time_offset_s,
        log: log.zip(imu_path.clone()),
        integrated,
        accelerometer,
        ups: Vec::new(),
        vignetting,
        flat_field,
        pose_sigma_deg,
        response,
        files_read,
        clip,
        frame_paths: frame_paths_kept,
        noise: std::sync::OnceLock::new(),
    };
    if cap.log.is_some() {
        for w in cap.place(time_offset_s)? {
            report.warn(&w);
        }
    }
    Ok(cap)
}

impl LoadedCapture {
    /// Places every frame in the IMU log at its stamp plus `offset_s` (a
    /// frame stamped `t` was taken at IMU time `t + offset_s`, issue 24):
    /// `q_imu`, `q_prior`, `prior_weights` and `times` anew, and the
    /// warnings for frames just outside the log (CONVENTIONS section 6).
    /// A capture without a log is left as it is.
    pub fn place(&mut self, offset_s: f64) -> Result<Vec<String>, CaptureJobError> {
        let Some((log, imu_path)) = &self.log else {
            return Ok(Vec::new());
        };
        let n = self.stamps.len();
        let (mut q_imu, mut q_prior, mut weights) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        let mut warnings = Vec::new();
        let half = prior_half_s(self.integrated.is_some());
        for (stamp, path) in self.stamps.iter().zip(&self.frame_paths) {
            let t = stamp + offset_s;
            let in_log = |e| frame_err(path, format!("{e} in {}", imu_path.display()));
            let (q, snapped) = log.at_frame(t).map_err(in_log)?;
            if let Some(s) = snapped {
                warnings.push(format!(
                    "{}: frame time {} s is {:.4} s {} IMU sample in {} (within one sample interval, {:.4} s): it takes that sample's orientation",
                    path.display(),
                    short_seconds(t),
                    s.by,
                    match s.end {
                        LogEnd::First => "before the first",
                        LogEnd::Last => "after the last",
                    },
                    imu_path.display(),
                    s.interval
                ));
            }
            let at = snapped.map_or(t, |s| s.time);
            q_prior.push(log.smoothed_at(at, half).map_err(in_log)?);
            weights.push(log.smoothed_weights(at, half).map_err(in_log)?);
            q_imu.push(q);
        }
        let t0 = log.times()[0];
        self.times = self.stamps.iter().map(|t| t + offset_s - t0).collect();
        self.ups = match &self.accelerometer {
            Some(acc) => self
                .stamps
                .iter()
                .map(|t| acc.up_at(t + offset_s))
                .collect(),
            None => Vec::new(),
        };
        self.q_imu = q_imu;
        self.q_prior = q_prior;
        self.prior_weights = weights;
        self.time_offset_s = offset_s;
        Ok(warnings)
    }
}

/// The 35 mm film frame's diagonal, millimetres: `FocalLengthIn35mmFilm`
/// is the focal length giving the same diagonal field (CIPA DC-008, as
/// ExifTool's `ScaleFactor35efl` reads it).
pub const FILM_35MM_DIAGONAL_MM: f64 = 43.266_615_305_567_87;

/// A camera without a focal length in `capture.json` takes its first
/// frame's EXIF (docs/capture.md, "Photos as phones store them"):
/// `FocalLengthIn35mmFilm` gives `fx = f35 / 43.27 mm x` the frame's
/// diagonal in pixels, else `FocalLength` times `FocalPlaneXResolution`
/// (pixels per millimetre on the sensor); the result is written into
/// `root`'s camera as `hfov_deg`, and the note naming it returned. A
/// frame that names no file, or a camera without a size, is left to the
/// parser's own errors.
fn focal_from_exif(
    root: &mut Value,
    json_path: &Path,
    inside: &dyn Fn(&str, &str) -> Result<PathBuf, CaptureError>,
) -> Result<Option<String>, CaptureJobError> {
    let file = root
        .get("frames")
        .and_then(|f| f.get(0))
        .and_then(|f| f.get("file"))
        .and_then(Value::as_str)
        .map(str::to_string);
    let cam = &root["camera"];
    let size = |k: &str| cam.get(k).and_then(Value::as_u64).filter(|n| *n > 0);
    let (Some(file), Some(w), Some(h)) = (file, size("width"), size("height")) else {
        return Ok(None);
    };
    let path = inside("frames[0].file", &file)?;
    let exif = io::read_exif(&path);
    let (w, h) = (w as f64, h as f64);
    let (fx, how) = match (exif.focal_35mm, exif.focal_mm, exif.focal_plane_px_per_mm) {
        (Some(f35), _, _) => (
            f35 / FILM_35MM_DIAGONAL_MM * w.hypot(h),
            format!("FocalLengthIn35mmFilm {f35} mm"),
        ),
        (None, Some(f), Some(px_per_mm)) => (
            f * px_per_mm,
            format!("FocalLength {f} mm at FocalPlaneXResolution {px_per_mm:.1} pixels/mm"),
        ),
        _ => {
            return Err(frame_err(
                &path,
                format!(
                    "{} gives the camera no focal length (hfov_deg or fx) and this frame's EXIF has neither FocalLengthIn35mmFilm nor FocalLength with FocalPlaneXResolution",
                    json_path.display()
                ),
            )
            .into())
        }
    };
    let hfov_deg = 2.0 * (w / (2.0 * fx)).atan().to_degrees();
    root["camera"]["hfov_deg"] = serde_json::json!(hfov_deg);
    Ok(Some(format!(
        "{}: no focal length in the camera: hfov_deg {hfov_deg:.2} (fx {fx:.1} pixels) from {} in the EXIF of {}",
        json_path.display(),
        how,
        path.display()
    )))
}

/// The orientation log `src` names (at `path`, its accelerometer log at
/// `accel`), as camera-to-world quaternions in CONVENTIONS' world
/// ([`crate::capture::set::logs`], [`crate::capture::device`]), and for a
/// log integrated from a gyroscope's rates, how many samples its bias
/// averages and its accelerometer log.
fn read_log(
    src: &ImuSource,
    path: &Path,
    accel: Option<(&Path, AccelFormat)>,
    report: &dyn JobReport,
) -> Result<(ImuLog, Option<usize>, Option<Accelerometer>), CaptureJobError> {
    let text = read_text(path, IMU_MAX_BYTES, "an IMU log of an hour at 1 kHz")?;
    let c = src.camera_to_device;
    match src.format {
        ImuFormat::Lightprobe => {
            let (log, warnings) = parse_imu_csv(path, &text)?;
            for w in warnings {
                report.warn(&w);
            }
            Ok((log, None, None))
        }
        ImuFormat::AndroidRotationVector
        | ImuFormat::AndroidGameRotationVector
        | ImuFormat::IosAttitude => {
            let (times, quats, warnings) = if src.format == ImuFormat::IosAttitude {
                parse_ios_log(path, &text)?
            } else {
                parse_android_log(path, &text)?
            };
            for w in warnings {
                report.warn(&w);
            }
            let quats = quats
                .into_iter()
                .map(|q| device::camera_from_z_up_log(q, c))
                .collect();
            Ok((ImuLog::new(times, quats), None, None))
        }
        ImuFormat::Gyroscope => {
            let (times, rates) = parse_gyroscope_log(path, &text)?;
            let (bias, still) = device::bias(&times, &rates, src.still_s).ok_or_else(|| {
                frame_err(
                    path,
                    format!(
                        "fewer than two samples in the first {} s (still_s), where the gyroscope's bias is measured",
                        src.still_s
                    ),
                )
            })?;
            let mut accelerometer = None;
            let start = match accel {
                None => DQuat::IDENTITY,
                Some((file, format)) => {
                    let text = read_text(
                        file,
                        IMU_MAX_BYTES,
                        "an accelerometer log of an hour at 1 kHz",
                    )?;
                    let (at, acc) = parse_accelerometer_log(file, &text, format)?;
                    let end = times[0] + src.still_s;
                    let still: Vec<DVec3> = at
                        .iter()
                        .zip(&acc)
                        .filter(|(t, _)| **t <= end)
                        .map(|(_, a)| *a)
                        .collect();
                    if still.is_empty() {
                        return Err(frame_err(
                            file,
                            format!("no sample in the gyroscope's first {} s (still_s), where gravity is measured", src.still_s),
                        )
                        .into());
                    }
                    let up = still.iter().sum::<DVec3>() / still.len() as f64;
                    let start = device::start_from_gravity(up, c).ok_or_else(|| {
                        frame_err(
                            file,
                            "the camera looks straight up or down while still: gravity gives no horizontal view direction to start the yaw from",
                        )
                    })?;
                    accelerometer = Accelerometer::new((at, acc), c, (&times, &rates), bias);
                    start
                }
            };
            let cr = c.rotation();
            let quats = device::integrate(&times, &rates, bias)
                .into_iter()
                .map(|d| (start * cr.inverse() * d * cr).normalize())
                .collect();
            Ok((ImuLog::new(times, quats), Some(still), accelerometer))
        }
    }
}

/// A time for a message: to the microsecond, trailing zeros dropped
/// (`-0.005`, never 300 digits of `-1e-300`).
fn short_seconds(t: f64) -> String {
    let s = format!("{t:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}
