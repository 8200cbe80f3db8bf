use lightprobe::io::{read_map, ReadOptions};
use lightprobe::sun::{fill, find};
fn main() {
    for path in std::env::args().skip(1) {
        let map = read_map(std::path::Path::new(&path), &ReadOptions::default()).unwrap();
        let name = std::path::Path::new(&path)
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .to_string();
        for tau in [0.25, 0.5, 0.75] {
            match find::find(&map, tau) {
                Ok(r) => {
                    let t = std::time::Instant::now();
                    let rm = fill::remove(&map, &r);
                    let ys = find::luminances(&rm.residual);
                    let (kmax, yres) = ys
                        .iter()
                        .cloned()
                        .enumerate()
                        .fold((0, 0.0), |a, (k, v)| if v > a.1 { (k, v) } else { a });
                    let ang = map
                        .grid()
                        .texel_dir(kmax)
                        .dot(rm.sun.dir())
                        .clamp(-1.0, 1.0)
                        .acos()
                        .to_degrees();
                    let above: Vec<f64> = ys
                        .iter()
                        .enumerate()
                        .filter(|(_, &v)| v > r.level)
                        .map(|(k, _)| {
                            map.grid()
                                .texel_dir(k)
                                .dot(rm.sun.dir())
                                .clamp(-1.0, 1.0)
                                .acos()
                                .to_degrees()
                        })
                        .collect();
                    let near = above.iter().filter(|&&a| a < 5.0).count();
                    println!("   residual peak at {ang:.2} deg from the sun; texels above level: {} ({} within 5 deg, min angle {:.2})", above.len(), near, above.iter().cloned().fold(f64::INFINITY, f64::min));
                    let dir = rm.sun.dir();
                    println!("{name:24} tau {tau} P {:.3e} B {:.3e} P/B {:.0} n {} r {:.2} deg E {:.3?} elev {:.1} resid peak {:.3e} (level {:.3e}) sweeps {} {:?}",
                        r.peak, r.sky, r.peak / r.sky, r.texels.len(), rm.sun.angular_radius_deg, rm.sun.irradiance, dir.y.asin().to_degrees(), yres, r.level, rm.sweeps, t.elapsed());
                }
                Err(e) => println!("{name:24} tau {tau} {}", e.describe()),
            }
        }
    }
}
