//! `prefilter`: an HDR environment map in, an irradiance map and Phong
//! reflection maps out (see the README and `prefilter --help`).
//!
//! Parsing in two levels: clap and the parsers of `prefilter_args` check
//! each value; the library's [`PrefilterRequest::validate`] checks the
//! combinations, and this file names each of its errors by the flags.

mod cli;
mod prefilter_args;

use lightprobe::io::Layout;
use lightprobe::pipeline::{
    run_prefilter, BrdfLut, ChainRequest, Gloss, InvalidJob, JobError, JobReport, LobeParam,
    PrefilterJob, PrefilterRequest, Texels,
};
use lightprobe::prefilter::{Bounds, Method, Options, ShOptions};
use prefilter_args::{Args, ShExportArg, SunArg};
use std::process::ExitCode;

/// Which flags the user typed (their defaults do not apply to
/// --mip-chain, and each list belongs to one lobe).
struct Typed {
    shininess: bool,
    roughness: bool,
    gloss: bool,
}

/// The library's request: the flags as given, not yet checked together.
fn request(args: Args, typed: Typed, texels: Texels, threads: usize) -> PrefilterRequest {
    PrefilterRequest {
        input: args.input,
        input_layout: args.input_layout.map(Layout::from),
        out_dir: args.out_dir,
        options: Options {
            method: args.method,
            sh: ShOptions {
                bands: args.sh_bands.into(),
                window: args.sh_window,
            },
            max_error: args.max_error,
            bounds: if args.no_bounds {
                Bounds::Off
            } else {
                Bounds::Tolerance(args.bounds_tolerance)
            },
        },
        irradiance: !args.no_irradiance,
        lobe: args.lobe,
        shininess: typed.shininess.then_some(args.shininess),
        roughness: typed.roughness.then_some(args.roughness),
        roughness_ladder: args.roughness_ladder,
        size: args.size,
        layout: args.layout.map(Layout::from),
        format: args.format.into(),
        texels,
        zstd: args.zstd,
        mip_chain: args.mip_chain.then_some(ChainRequest {
            count: args.mip_count.map(usize::from),
            gloss: typed.gloss.then_some(Gloss {
                scale: args.gloss_scale,
                bias: args.gloss_bias,
            }),
            exclude_base: args.exclude_base,
        }),
        sanitize: args.sanitize,
        preview: args.preview,
        threads,
        sh_coefficients: args.sh_coefficients,
        sh_exports: args
            .sh_export
            .iter()
            .map(|engine| match engine {
                ShExportArg::Three => lightprobe::prefilter::ShEngine::Three,
                ShExportArg::Filament => lightprobe::prefilter::ShEngine::Filament,
                ShExportArg::Babylon => lightprobe::prefilter::ShEngine::Babylon,
                ShExportArg::Unity => lightprobe::prefilter::ShEngine::Unity,
            })
            .collect(),
        sun: (args.sun == SunArg::Auto).then_some(args.sun_threshold),
        brdf_lut: args.brdf_lut.map(|path| BrdfLut {
            path,
            size: args.brdf_lut_size,
        }),
        gltf_ibl: args.gltf_ibl,
    }
}

/// The texel encoding `--encode` and its aliases `--half` and `--rgb9e5`
/// give (f32 when none is given), BC6H at `--bc6h-quality`, and the flag
/// that gave it, for messages; an alias that names another encoding than
/// `--encode`, or `--bc6h-quality` without `--encode bc6h`, is a usage
/// error.
fn encoding(args: &Args) -> Result<(Texels, String), String> {
    let (texels, flag) = chosen_encoding(args)?;
    match (texels, args.bc6h_quality) {
        (Texels::Bc6h(_), Some(quality)) => Ok((Texels::Bc6h(quality.into()), flag)),
        (_, Some(_)) => Err(format!(
            "--bc6h-quality applies to --encode bc6h, not {flag}"
        )),
        (_, None) => Ok((texels, flag)),
    }
}

/// [`encoding`] before `--bc6h-quality`.
fn chosen_encoding(args: &Args) -> Result<(Texels, String), String> {
    let alias = match (args.half, args.rgb9e5) {
        (true, _) => Some((Texels::Half, "--half")),
        (false, true) => Some((Texels::Rgb9e5, "--rgb9e5")),
        (false, false) => None,
    };
    match (args.encode.map(Texels::from), alias) {
        (Some(e), Some((a, flag))) if e != a => Err(format!(
            "{flag} is --encode {}, which contradicts --encode {}",
            a.name(),
            e.name()
        )),
        (Some(e), _) => Ok((e, format!("--encode {}", e.name()))),
        (None, Some((a, flag))) => Ok((a, flag.to_string())),
        (None, None) => Ok((Texels::Float, "--encode f32".to_string())),
    }
}

/// The library's error in the flags' words; `encode` is the flag that
/// chose the texel encoding.
fn flag_message(error: &InvalidJob, encode: &str) -> String {
    let flag = |param: &LobeParam| param.name();
    match error {
        InvalidJob::ShininessForGgx => {
            "--shininess applies to --lobe phong; --lobe ggx takes --roughness".into()
        }
        InvalidJob::RoughnessForPhong => "--roughness applies to --lobe ggx".into(),
        InvalidJob::GlossForGgx => "--gloss-scale and --gloss-bias make cmft's Phong ladder; \
                                    --lobe ggx takes --roughness"
            .into(),
        InvalidJob::LadderOutsideGgxChain => {
            "--roughness-ladder applies to --mip-chain --lobe ggx".into()
        }
        InvalidJob::LadderAndRoughness => "--roughness-ladder and a typed --roughness list both \
                                           set the chain's levels; give one"
            .into(),
        InvalidJob::NothingToDo => "nothing to do: --no-irradiance and no --shininess".into(),
        InvalidJob::HalfInHdr => format!("{encode} needs --format exr, ktx2 or dds"),
        InvalidJob::PackedOutsideContainer { .. } => {
            format!("{encode} needs --format ktx2 or dds")
        }
        InvalidJob::ZstdOutsideKtx2 => "--zstd needs --format ktx2".into(),
        InvalidJob::LayoutOfContainer { format, layout } => format!(
            "--format {} writes one cube file: --layout {} does not apply",
            format.extension(),
            layout.name()
        ),
        InvalidJob::ChainOutsideContainer => "--mip-chain needs --format ktx2 or dds".into(),
        InvalidJob::EnvNeedsGgxChain => "--format env needs --lobe ggx --mip-chain".into(),
        InvalidJob::EnvFixes { setting } => env_fixes(setting, encode),
        InvalidJob::EnvSize { size } => {
            format!("--format env needs a --size that is a power of two, not {size}")
        }
        InvalidJob::ChainLength {
            param,
            values,
            levels,
        } => format!(
            "--mip-chain: --{} has {values} values but the chain has {levels} levels (--mip-count)",
            flag(param)
        ),
        InvalidJob::ChainOrder { param } => format!(
            "--mip-chain: --{} lists one value per level, {} first",
            flag(param),
            lightprobe::pipeline::chain_order(*param)
        ),
        InvalidJob::GltfWithoutGgxChain => "--gltf-ibl needs --mip-chain --lobe ggx".into(),
        InvalidJob::GltfAndLadder => "--gltf-ibl fixes the chain's levels by Babylon's glTF \
                                      loader; --roughness-ladder and --roughness do not apply"
            .into(),
        InvalidJob::GltfWithEnv => "--gltf-ibl and --format env hold different levels \
                                    (Babylon's glTF and .env rules); write them in two runs"
            .into(),
        InvalidJob::GltfSize { size } => {
            format!("--gltf-ibl: the cube's side (--size) is a power of two, not {size}")
        }
        InvalidJob::GltfName { name } => {
            format!("--gltf-ibl takes a plain file name ending in .gltf (written into OUTDIR), not {name:?}")
        }
        InvalidJob::SameValue {
            param,
            first,
            second,
        } => format!(
            "--{}: {first} and {second} are the same {}",
            flag(param),
            param.name()
        ),
    }
}

/// What `--format env` fixes itself, in the flags' words.
fn env_fixes(setting: &str, encode: &str) -> String {
    let flag = match setting {
        "texel encoding" => {
            return format!(
                "--format env fixes its own encoding (RGBD PNG): {encode} does not apply"
            )
        }
        "level count" => "--mip-count (its levels go down to 1 x 1)",
        "roughness ladder" => "--roughness-ladder (its levels follow Babylon's rule)",
        _ => "a --roughness list (its levels follow Babylon's rule)",
    };
    format!("--format env fixes its own levels: {flag} does not apply")
}

fn main() -> ExitCode {
    let (args, given) = cli::parse::<Args>();
    // Flags the chosen method never reads, with the methods that read
    // them: a user who typed one would otherwise believe it took effect.
    let method_flags: Vec<(&str, &[Method])> = [
        (
            "max_error",
            "--max-error",
            &[Method::Reduced, Method::Auto][..],
        ),
        ("sh_bands", "--sh-bands", &[Method::Sh, Method::Auto][..]),
        ("sh_window", "--sh-window", &[Method::Sh, Method::Auto][..]),
        (
            "bounds_tolerance",
            "--bounds-tolerance",
            &[Method::Accurate, Method::Reduced, Method::Auto][..],
        ),
        (
            "no_bounds",
            "--no-bounds",
            &[Method::Accurate, Method::Reduced, Method::Auto][..],
        ),
    ]
    .into_iter()
    // --sh-coefficients reads --sh-bands whatever the method.
    .filter(|&(id, _, _)| given(id) && !(id == "sh_bands" && given("sh_coefficients")))
    .map(|(_, flag, methods)| (flag, methods))
    .collect();
    if given("sun_threshold") && args.sun == SunArg::Off {
        cli::exit_usage("--sun-threshold applies to --sun auto".to_string());
    }
    let typed = Typed {
        shininess: given("shininess"),
        roughness: given("roughness"),
        gloss: given("gloss_scale") || given("gloss_bias"),
    };
    let (texels, encode) = encoding(&args).unwrap_or_else(|e| cli::exit_usage(e));
    if args.format == prefilter_args::FormatArg::Env
        && (args.encode.is_some() || args.half || args.rgb9e5)
    {
        cli::exit_usage(env_fixes("texel encoding", &encode));
    }
    let (quiet, json, threads) = (args.quiet.quiet, args.json, args.threads);
    let threads = match threads.install() {
        Ok(n) => n,
        Err(code) => return code,
    };
    let job: PrefilterJob = request(args, typed, texels, threads)
        .validate()
        .unwrap_or_else(|e| cli::exit_usage(flag_message(&e, &encode)));
    let reporter = cli::Reporter::new(quiet);
    let method = job.options.method;
    for (flag, methods) in method_flags {
        if !methods.contains(&method) {
            let names: Vec<&str> = methods.iter().map(|m| m.name()).collect();
            let listed = match names.split_last() {
                Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
                _ => names.join(""),
            };
            reporter.warn(&format!(
                "{flag} only applies to --method {listed}; ignored with --method {}",
                method.name()
            ));
        }
    }
    match run_prefilter(&job, &reporter) {
        Ok(manifest) => {
            if json {
                print!("{}", manifest.to_json());
            } else if !quiet {
                for out in &manifest.outputs {
                    println!(
                        "{}: {} x {} {}, {:.2} s",
                        job.out_dir.join(&out.path).display(),
                        out.width,
                        out.height,
                        out.layout,
                        out.seconds
                    );
                }
            }
            ExitCode::SUCCESS
        }
        Err(JobError::Overwrite(o)) => cli::fail_usage(&o),
        Err(e) => cli::fail(&e),
    }
}
