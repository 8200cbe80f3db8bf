//! The lobe flags that `prefilter` and `compare study` share: `--lobe
//! phong|ggx`, the `--roughness` parser, and the usage errors of a list
//! typed for the other lobe (`--shininess` belongs to phong, `--roughness`
//! to ggx). Only those two binaries include this file (`#[path]`), so the
//! binaries without a lobe do not carry it as dead code.

use clap::ValueEnum;
use lightprobe::pipeline::Shininess;

/// `--lobe`: the reflection maps' lobe.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LobeArg {
    Phong,
    Ggx,
}

/// One `--roughness` value: a number in `[0, 1]`, kept as typed.
pub fn parse_roughness(text: &str) -> Result<Shininess, String> {
    let text = text.trim();
    let value: f64 = text
        .parse()
        .map_err(|_| format!("{text:?} is not a number"))?;
    // NaN and the infinities fall outside the range too.
    if !(0.0..=1.0).contains(&value) {
        return Err(format!("{text} is not a roughness in [0, 1]"));
    }
    Ok(Shininess {
        value,
        text: text.to_string(),
    })
}

/// Refuses a list typed for the other lobe: `--shininess` with `--lobe
/// ggx`, `--roughness` with `--lobe phong` (the default).
pub fn check_typed(
    lobe: LobeArg,
    shininess_typed: bool,
    roughness_typed: bool,
) -> Result<(), clap::Error> {
    let usage = |message: &str| {
        clap::Error::raw(
            clap::error::ErrorKind::ArgumentConflict,
            format!("{message}\n"),
        )
    };
    match lobe {
        LobeArg::Ggx if shininess_typed => Err(usage(
            "--shininess applies to --lobe phong; --lobe ggx takes --roughness",
        )),
        LobeArg::Phong if roughness_typed => Err(usage("--roughness applies to --lobe ggx")),
        _ => Ok(()),
    }
}
