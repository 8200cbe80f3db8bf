//! `capture-merge`: a loaded capture to a map, its coverage PNG and its
//! report, staged and committed together.

use super::*;
use crate::capture::refine::clock::{self, ClockFrame, ClockOffset, CoarseFrame, CoarseOffset};

/// Where a merge's response comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum ResponseSource {
    /// A file (`--response` or `capture.json`'s `response`).
    File(PathBuf),
    /// Recovered from the capture.
    Capture,
}

/// `capture-merge CAPTURE_DIR -o OUT`.
#[derive(Clone, Debug)]
pub struct MergeJob {
    /// The capture folder.
    pub capture: PathBuf,
    /// The map (`.exr` or `.hdr`).
    pub output: PathBuf,
    /// Output width (height is half).
    pub width: usize,
    /// `--response`, overriding `capture.json`.
    pub response: Option<PathBuf>,
    /// How unseen texels are filled.
    pub fill: Fill,
    /// Coverage PNG.
    pub coverage: Option<PathBuf>,
    /// Report JSON.
    pub report: Option<PathBuf>,
    /// Whether to refine the IMU orientations by feature matching.
    pub refine: Refine,
    /// Whether `capture.json` may name files outside the capture's folder.
    pub outside_paths: OutsidePaths,
    /// The camera-IMU clock offset.
    pub time_offset: TimeOffset,
}

/// Where the camera-IMU clock offset comes from (issue 24).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeOffset {
    /// `capture.json`'s `time_offset_s` (0 when it gives none).
    Capture,
    /// `--time-offset S`, overriding it.
    Seconds(f64),
    /// `--time-offset auto`: estimated from the frames taken while turning
    /// ([`crate::capture::refine::clock`]), starting from `capture.json`'s.
    Auto,
}

/// Refinements run at most while the estimated clock offset moves.
pub const MAX_CLOCK_PASSES: usize = 3;
/// The estimate has settled when it moves by less than this, seconds.
pub const CLOCK_SETTLED_S: f64 = 0.0005;

/// Orientation refinement.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refine {
    /// Features matched against the running merge, Kabsch in RANSAC.
    Features,
    /// The IMU orientations as they are.
    None,
}

/// What a merge produced.
pub struct MergeOutcome {
    /// The merged map and texel states.
    pub merged: Merged,
    /// The report (as written with `--report`).
    pub report: Value,
}

pub(super) fn quat_json(q: DQuat) -> Value {
    json!([q.w, q.x, q.y, q.z])
}

/// Reads a capture, merges it and writes the map, coverage and report.
pub fn run_merge(job: &MergeJob, report: &dyn JobReport) -> Result<MergeOutcome, CaptureJobError> {
    let started = Instant::now();
    io::Format::from_path(&job.output)?;
    check_output(&job.output)?;
    for p in job.coverage.iter().chain(&job.report) {
        check_output(p)?;
    }
    let targets: Vec<&Path> = std::iter::once(job.output.as_path())
        .chain(job.coverage.as_deref())
        .chain(job.report.as_deref())
        .collect();
    for (k, a) in targets.iter().enumerate() {
        if targets[..k].contains(a) {
            return Err(IoError::Write {
                path: a.to_path_buf(),
                source: std::io::Error::other("named for two outputs of the same run"),
            }
            .into());
        }
    }
    let mut cap = load_capture_with(&job.capture, job.outside_paths, report)?;
    let head = cap.pose_sigma_deg.is_some();
    if head && job.time_offset != TimeOffset::Capture {
        return Err(frame_err(
            &job.capture,
            "--time-offset is the clock offset between frames and an IMU log; this capture gives head poses and no log",
        )
        .into());
    }
    if job.time_offset == TimeOffset::Auto && job.refine == Refine::None {
        return Err(frame_err(
            &job.capture,
            "--time-offset auto measures the offset with the features refinement matches; it cannot run with --refine none",
        )
        .into());
    }
    if let TimeOffset::Seconds(s) = job.time_offset {
        for w in cap.place(s)? {
            report.warn(&w);
        }
    }
    let offset_source = match job.time_offset {
        TimeOffset::Capture => "capture.json",
        TimeOffset::Seconds(_) => "--time-offset",
        TimeOffset::Auto => "estimated",
    };
    let inputs: Vec<PathBuf> = cap
        .files_read
        .iter()
        .cloned()
        .chain(job.response.clone())
        .collect();
    refuse_overwrite(targets.iter().copied(), &inputs)?;
    // Staged once the inputs are known good: a bad input leaves not even
    // a staging folder behind.
    let staged = StagedOutputs::new(&targets, "capture-merge")?;
    let named = job.response.clone().or(cap.response.clone());
    let clip = cap.clip.clip;
    // Frames start where the IMU puts them (CONVENTIONS section 6).
    let placed = imu_placed(&cap);
    let (response, source, samples): (InverseResponse, ResponseSource, Option<usize>) = match named
    {
        Some(path) => {
            let (r, warnings) = read_response_file(&path)?;
            for w in warnings {
                report.warn(&w);
            }
            (r, ResponseSource::File(path), None)
        }
        None => {
            // A flat field needs a response to be linearised: the first
            // recovery goes without it (the polynomial is divided out).
            let rec = recover_response(&placed, &cap.camera, &cap.vignetting, DEFAULT_LAMBDA, &clip, cap.noise()).ok_or_else(|| {
                frame_err(
                    &job.capture,
                    "no response given and no scene point is seen at two exposures to recover one; pass --response FILE",
                )
            })?;
            (rec.response, ResponseSource::Capture, Some(rec.samples))
        }
    };
    let refine_placed = |cap: &LoadedCapture| {
        let input: Vec<RefineFrame> = cap
            .frames
            .iter()
            .zip(&cap.q_imu)
            .zip(&cap.q_prior)
            .zip(&cap.times)
            .zip(cap.noise())
            .zip(&cap.prior_weights)
            .enumerate()
            .map(
                |(k, (((((frame, &imu), &prior), &t), noise), weights))| RefineFrame {
                    frame,
                    imu,
                    prior,
                    t,
                    noise: noise[1],
                    weights,
                    up: cap.ups.get(k).copied().flatten(),
                },
            )
            .collect();
        let priors = match (cap.pose_sigma_deg, cap.integrated) {
            (Some(sigma_deg), _) => Priors::Head { sigma_deg },
            (None, None) => Priors::Imu,
            (None, Some(still_samples)) => Priors::Gyroscope { still_samples },
        };
        refine(&input, &cap.camera, &response, &clip, priors)
    };
    let mut clock: Option<(ClockOffset, usize)> = None;
    let mut coarse: Option<CoarseOffset> = None;
    let refined: Option<Refinement> = match job.refine {
        Refine::None => None,
        Refine::Features => {
            let passes = if job.time_offset == TimeOffset::Auto {
                MAX_CLOCK_PASSES
            } else {
                1
            };
            let auto = job.time_offset == TimeOffset::Auto;
            report.output_started("refine", (passes + usize::from(auto)) as u64);
            if auto {
                if let Some((log, _)) = &cap.log {
                    let frames: Vec<CoarseFrame> = cap
                        .frames
                        .iter()
                        .zip(&cap.stamps)
                        .zip(cap.noise())
                        .map(|((frame, &stamp), noise)| CoarseFrame {
                            frame,
                            stamp,
                            noise: noise[1],
                        })
                        .collect();
                    let allowed = log_allowed(log, &cap.stamps);
                    coarse = clock::coarse(
                        &frames,
                        log,
                        &cap.camera,
                        &response,
                        &clip,
                        cap.time_offset_s,
                        allowed,
                    );
                }
                report.advance(1);
                if let Some(c) = coarse.filter(|c| c.offset_s != cap.time_offset_s) {
                    cap.place(c.offset_s)?;
                }
            }
            let start = cap.time_offset_s;
            let mut r = refine_placed(&cap);
            report.advance(1);
            for pass in 1..passes {
                let Some((log, _)) = &cap.log else { break };
                let frames: Vec<ClockFrame> = cap
                    .stamps
                    .iter()
                    .zip(&r.frames)
                    .filter_map(|(&stamp, f)| f.set.map(|set| ClockFrame { stamp, q: f.q, set }))
                    .collect();
                let drift = matches!(r.model, Model::Drift { .. });
                let allowed = log_allowed(log, &cap.stamps);
                let Some(e) = clock::estimate(log, &frames, drift, cap.integrated, start, allowed)
                else {
                    break;
                };
                clock = Some((e, pass));
                if !e.determined || (e.offset_s - cap.time_offset_s).abs() < CLOCK_SETTLED_S {
                    break;
                }
                // Placed anew at the estimate (a frame the shift takes out
                // of the log is an error, as at load) and refined again.
                cap.place(e.offset_s)?;
                r = refine_placed(&cap);
                report.advance(1);
            }
            report.output_finished();
            Some(r)
        }
    };
    // Placed again: an estimated clock offset moves the IMU's placement.
    let placed = imu_placed(&cap);
    let placed: Vec<Placed> = match &refined {
        None => placed,
        Some(r) => placed
            .iter()
            .zip(&r.frames)
            .map(|(p, r)| Placed { q: r.q, ..*p })
            .collect(),
    };
    // A response recovered from the capture is recovered again once the
    // frames are refined: recovery pairs the pixels that land on the same
    // direction, and the IMU's placement pairs pixels degrees apart (16
    // pixels of a 640 x 480 frame at 1.5 degrees), which bends the curve
    // away from code 128 and casts the map (blue -3 % in
    // scripts/pipeline.sh's capture before this pass).
    let (response, samples) = match (&source, &refined) {
        (ResponseSource::Capture, Some(_)) => {
            let vignetting = cap.vignetting_for(&response, &job.capture)?;
            match recover_response(
                &placed,
                &cap.camera,
                &vignetting,
                DEFAULT_LAMBDA,
                &clip,
                cap.noise(),
            ) {
                Some(rec) => (rec.response, Some(rec.samples)),
                None => (response, samples),
            }
        }
        _ => (response, samples),
    };
    let height = job.width / 2;
    report.output_started("merge", height as u64);
    let vignetting = cap.vignetting_for(&response, &job.capture)?;
    let merged = merge(
        &placed,
        &cap.camera,
        &vignetting,
        &response,
        &clip,
        job.width,
        job.fill,
        &|n| report.advance(n),
    );
    report.output_finished();
    let frames_json: Vec<Value> = cap
        .files
        .iter()
        .zip(&cap.q_imu)
        .enumerate()
        .map(|(k, (f, &q))| match &refined {
            None => json!({"file": f, "q_imu": quat_json(q), "q_refined": quat_json(q),
                           "correction_deg": 0.0, "inliers": Value::Null, "refined": false}),
            Some(r) => {
                let r = &r.frames[k];
                json!({"file": f, "q_imu": quat_json(q), "q_refined": quat_json(r.q),
                       "correction_deg": angle_between_deg(q, r.q),
                       "inliers": r.inliers, "edges": r.edges, "refined": r.linked,
                       "set": r.set,
                       "gravity": cap.ups.get(k).is_some_and(Option::is_some),
                       "rejected": r.unlinked.map(|u| u.describe())})
            }
        })
        .collect();
    if let Some(r) = &refined {
        let alone = r.frames.iter().filter(|x| !x.linked).count();
        if alone > 0 {
            report.warn(&format!(
                "{}: {alone} of {} frames matched no other frame and keep their {}{}, or follow the bracket mates they share {} with (see the report's refinement)",
                job.capture.display(),
                r.frames.len(),
                if head { "head pose" } else { "IMU orientation" },
                match r.model {
                    Model::Drift { .. } => ", less the IMU's drift",
                    _ => "",
                },
                if head { "a head setting" } else { "IMU samples" }
            ));
        }
    }
    let mut response_doc = response_json(&response);
    match &source {
        ResponseSource::File(p) => response_doc["source"] = json!(p.display().to_string()),
        ResponseSource::Capture => {
            response_doc["source"] = json!("capture");
            response_doc["samples"] = json!(samples);
        }
    }
    let doc = json!({
        "tool": "capture-merge",
        "version": env!("CARGO_PKG_VERSION"),
        "capture": job.capture.display().to_string(),
        "output": job.output.display().to_string(),
        "width": job.width,
        "height": height,
        "refine": match job.refine { Refine::Features => "features", Refine::None => "none" },
        "orientations": if head { "head" } else { "imu" },
        "lens": cap.camera.lens.name(),
        "vignetting": match (&cap.flat_field, &cap.vignetting) {
            (Some(_), _) => "flat_field",
            (None, Vignetting::None) => "none",
            (None, _) => "polynomial",
        },
        "refinement": refined.as_ref().map(refinement_json),
        "time_offset_s": if head { Value::Null } else { json!(cap.time_offset_s) },
        "time_offset": if head { Value::Null } else { time_offset_json(offset_source, coarse.as_ref(), clock.as_ref(), cap.time_offset_s) },
        "clip": {"margin": cap.clip.clip.margin, "samples": cap.clip.samples},
        "frames": frames_json,
        "response": response_doc,
        "coverage": merged.coverage,
        "saturated": merged.saturated,
        "seconds": started.elapsed().as_secs_f64(),
    });
    let out = &job.output;
    io::write_map(&merged.map, &staged.path(out), &WriteOptions::default())
        .map_err(|e| staged.rename_error(out, e))?;
    if let Some(p) = &job.coverage {
        io::write_frame(
            &staged.path(p),
            &coverage_image(&merged, job.width, job.fill),
        )
        .map_err(|e| staged.rename_error(p, e))?;
    }
    if let Some(p) = &job.report {
        write_json(&staged.path(p), &doc).map_err(|e| staged.rename_error(p, e))?;
    }
    let last: Vec<&str> = job
        .report
        .iter()
        .filter_map(|p| p.file_name().and_then(|n| n.to_str()))
        .collect();
    staged.commit(&targets, &last)?;
    Ok(MergeOutcome {
        merged,
        report: doc,
    })
}

/// The clock offsets that keep every frame's time (stamp plus offset)
/// inside `log`.
fn log_allowed(log: &ImuLog, stamps: &[f64]) -> (f64, f64) {
    let (first, last) = (log.times()[0], log.times()[log.times().len() - 1]);
    let (lo, hi) = stamps
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| {
            (a.min(t), b.max(t))
        });
    (first - lo, last - hi)
}

/// Every frame where the IMU puts it (CONVENTIONS section 6), at the
/// clock offset the capture is placed at.
fn imu_placed(cap: &LoadedCapture) -> Vec<Placed<'_>> {
    cap.frames
        .iter()
        .zip(&cap.q_imu)
        .zip(&cap.ln_t)
        .map(|((frame, &q), &ln_t)| Placed { frame, q, ln_t })
        .collect()
}

/// The report's account of the clock offset: where it came from and, when
/// estimated, how ([`crate::capture::refine::clock`]).
fn time_offset_json(
    source: &str,
    coarse: Option<&CoarseOffset>,
    clock: Option<&(ClockOffset, usize)>,
    used: f64,
) -> Value {
    let mut v = fine_offset_json(source, clock, used);
    if let (Some(c), Some(o)) = (coarse, v.as_object_mut()) {
        let how = if c.pairs == 0 {
            "no pair of frames changes its predicted rotation by more than the search across the offsets: the start is kept".to_string()
        } else if c.matched == 0 {
            format!("none of {} pairs whose predicted rotation depends on the offset matched at any offset: the start is kept", c.pairs)
        } else {
            format!("{} of {} pairs whose predicted rotation depends on the offset matched along it ({} matchings); the offset where their predictions best agree with the rotations they measured", c.matched, c.pairs, c.matchings)
        };
        o.insert(
            "coarse".into(),
            json!({"estimate_s": c.offset_s, "interval_s": [c.interval_s.0, c.interval_s.1],
                   "pairs": c.pairs, "matched": c.matched, "residual_rms_deg": c.rms_deg,
                   "matchings": c.matchings, "how": how}),
        );
    }
    v
}

/// [`time_offset_json`] less the coarse search.
fn fine_offset_json(source: &str, clock: Option<&(ClockOffset, usize)>, used: f64) -> Value {
    match (source, clock) {
        ("estimated", Some((e, passes))) => json!({
            "source": if e.determined { "estimated" } else { "not determined" },
            "how": if e.determined {
                format!("the offset whose IMU placements best agree with the refined orientations of {} linked frames ({} taken while turning), after {passes} refinement{}", e.frames, e.turning, if *passes == 1 { "" } else { "s" })
            } else {
                format!("the {} linked frames ({} taken while turning) fit every offset within the search alike; the starting offset {used} s is kept", e.frames, e.turning)
            },
            "estimate_s": e.offset_s,
            "interval_s": [e.interval_s.0, e.interval_s.1],
            "residual_rms_deg": e.rms_deg,
            "residual_rms_at_start_deg": e.rms_start_deg,
            "frames": e.frames,
            "turning": e.turning,
        }),
        ("estimated", None) => json!({
            "source": "not determined",
            "how": format!("too few linked frames to measure it; the starting offset {used} s is kept"),
        }),
        (source, _) => json!({"source": source}),
    }
}

/// The report's account of a refinement: what was done with the IMU and
/// why, and the measured noise levels.
fn refinement_json(r: &Refinement) -> Value {
    let head = matches!(r.priors, Priors::Head { .. });
    let confidence = 100.0 * crate::capture::refine::solve::DRIFT_CONFIDENCE;
    let test = |chi2: f64, redundancy: f64| {
        format!(
            "chi-square {chi2:.1}, against {:.1} for 3 and {redundancy:.0} degrees of freedom (3 times F's quantile, the IMU's noise being measured)",
            crate::capture::refine::solve::drift_threshold(redundancy.max(1.0))
        )
    };
    let (model, why, drift) = match r.model {
        Model::Drift {
            rate,
            standard_error,
            chi2,
            redundancy,
        } => (
            "drift",
            format!(
                "the IMU's drift differs from zero at {confidence} % confidence ({}): removed",
                test(chi2, redundancy)
            ),
            json!({"deg_per_s": [rate.x.to_degrees(), rate.y.to_degrees(), rate.z.to_degrees()],
                   "standard_error_deg_per_s": standard_error.to_degrees(), "chi2": chi2,
                   "redundancy": redundancy}),
        ),
        Model::Offset { .. } if head => (
            "offset",
            "a panoramic head's poses carry no time to drift with: each matched set keeps the mean of its stated poses (images fix the frames relative to each other, not the world's orientation)".to_string(),
            Value::Null,
        ),
        Model::Offset { chi2, redundancy } => (
            "offset",
            format!(
                "the drift the matched frames show ({}) does not differ from zero at {confidence} % confidence: each matched set keeps the IMU's mean orientation",
                test(chi2, redundancy)
            ),
            json!({"chi2": chi2, "redundancy": redundancy}),
        ),
        Model::None if r.edges > 0 => (
            "none",
            format!(
                "{} pairs matched, but none agreed with the {} and the other pairs: every frame keeps its {}",
                r.edges,
                if head { "stated poses" } else { "IMU" },
                if head { "head pose" } else { "IMU orientation" }
            ),
            Value::Null,
        ),
        Model::None => (
            "none",
            format!(
                "no pair of frames matched: every frame keeps its {}",
                if head { "head pose" } else { "IMU orientation" }
            ),
            Value::Null,
        ),
    };
    let finite = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
    json!({
        "model": model,
        "why": why,
        "drift": drift,
        "pairs": r.pairs,
        "edges": r.edges,
        "edges_kept": r.kept,
        "sets": r.sets,
        "rounds": r.rounds,
        "match_noise_px": finite(r.match_noise_px),
        "imu_noise_deg": finite(r.imu_noise_deg),
        "gravity_frames": r.gravity_frames,
        "gravity_noise_deg": r.gravity_noise_deg.map_or(Value::Null, finite),
        "prior": match r.priors {
            Priors::Imu => "imu",
            Priors::Gyroscope { .. } => "gyroscope",
            Priors::Head { .. } => "head poses",
        },
    })
}

/// Coverage colour of a texel seen by at least one frame, unclipped.
pub const COVERAGE_SEEN: [u8; 3] = [255, 255, 255];
/// A texel clipped in every frame that saw it: a lower bound.
pub const COVERAGE_SATURATED: [u8; 3] = [255, 0, 0];
/// A texel no frame saw, filled by `--fill nearest` or `blur`.
pub const COVERAGE_FILLED: [u8; 3] = [0, 0, 255];
/// A texel no frame saw, left 0 (`--fill none`).
pub const COVERAGE_UNSEEN: [u8; 3] = [0, 0, 0];

/// The coverage PNG: one pixel per texel, coloured by what became of it.
/// Unseen texels are black when left 0 and blue when filled (red 0 in
/// both, so "seen" is "red channel non-zero").
fn coverage_image(m: &Merged, width: usize, fill: Fill) -> io::Frame8 {
    let codes = m
        .state
        .iter()
        .flat_map(|s| match (s, fill) {
            (TexelState::Seen, _) => COVERAGE_SEEN,
            (TexelState::Saturated, _) => COVERAGE_SATURATED,
            (TexelState::Unseen, Fill::None) => COVERAGE_UNSEEN,
            (TexelState::Unseen, Fill::Nearest | Fill::Blur) => COVERAGE_FILLED,
        })
        .collect();
    io::Frame8 {
        width,
        height: width / 2,
        codes,
    }
}
