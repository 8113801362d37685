//! Renders split across processes or machines: a *partial film* holds the sums of a range of
//! sample passes ([`crate::RenderConfig::first_pass`]) with what must agree for films to be
//! merged (the scene's hash and every setting that changes the samples), and
//! [`PartialFilm::merge`] adds any set of them with disjoint pass ranges into the film of one
//! render of all their passes.
//!
//! The film's sums, squares and AOVs are exact fixed point (`shaders/shared/film.wgsl`), so for the
//! methods whose samples reach the film through camera paths alone (pt, vpl without caustic
//! splats) a merge equals the one-process render bit for bit, on the same adapter. Splats
//! (lt, bpt, vpl's caustics) are summed within each pass by GPU atomics, whose order varies
//! from run to run even in one process, before the pass is folded into the exact sums:
//! merged, they agree with one render to that rounding.
//!
//! The file: the line `veach partial film 1`, then `key=value` lines (the key entries, then
//! `passes=A..B` once per range), a blank line, then the sums' arrays as little-endian 32-bit
//! words, each preceded by its length in words (u64).

use crate::error::{Error, Result};
use crate::film::FilmSums;
use crate::integrators::{Method, RenderConfig};
use std::io::{Read, Write};
use std::path::Path;

const MAGIC: &str = "veach partial film 2";

/// The sums of some sample passes of a render, with what identifies the render.
#[derive(Clone, Debug, PartialEq)]
pub struct PartialFilm {
    /// What must agree between films to merge them, in order: `scene` (the uploaded scene's
    /// and camera's hash) and the settings that change the samples.
    pub key: Vec<(String, String)>,
    /// The pass ranges `[start, end)` the sums hold, sorted and disjoint.
    pub ranges: Vec<(u32, u32)>,
    /// The sums.
    pub sums: FilmSums,
}

/// The merge key of a render of `config` over a scene of hash `scene_hash`, with
/// `paths_in_flight` path slots: the settings that change which samples a pass draws. (The
/// paths in flight change them only for bpt's light vertex cache, whose sub-passes share
/// light vertices.)
pub fn render_key(
    scene_hash: u64,
    config: &RenderConfig,
    paths_in_flight: u32,
) -> Vec<(String, String)> {
    let mut key = vec![
        ("scene".to_string(), format!("{scene_hash:016x}")),
        ("method".into(), config.method.to_string()),
        ("size".into(), format!("{}x{}", config.width, config.height)),
        ("max_depth".into(), config.max_depth.to_string()),
        ("seed".into(), config.seed.to_string()),
        ("aovs".into(), config.aovs.to_string()),
    ];
    let mut add = |k: &str, v: String| key.push((k.to_string(), v));
    // (Only for sobol, so that the independent films of versions before samplers still merge.)
    if config.sampler != crate::Sampler::Independent {
        add("sampler", config.sampler.to_string());
    }
    match config.method {
        Method::Pt => add("balance_heuristic", config.balance_heuristic.to_string()),
        Method::Lt => {}
        Method::Bpt => {
            add("balance_heuristic", config.balance_heuristic.to_string());
            add("technique_depth", config.technique_depth.to_string());
            add("light_vertices", config.light_vertices.to_string());
            if config.light_vertices == crate::LightVertices::Cache {
                add("paths_in_flight", paths_in_flight.to_string());
            }
        }
        Method::Vpl => {
            add("vpls", config.vpl.count.to_string());
            let clamp = config
                .vpl
                .clamp
                .map_or("none".into(), |c| c.to_bits().to_string());
            add("clamp_bits", clamp);
            add("caustics", config.vpl.caustics.to_string());
        }
        Method::Vcm | Method::Ppm => {
            if config.method == Method::Vcm {
                add("balance_heuristic", config.balance_heuristic.to_string());
            }
            let radius = config
                .merge
                .radius
                .map_or("default".into(), |r| r.to_bits().to_string());
            add("radius_bits", radius);
            add("alpha_bits", config.merge.alpha.to_bits().to_string());
            // The light subpaths a camera vertex merges with are its sub-pass's.
            add("paths_in_flight", paths_in_flight.to_string());
        }
    }
    key
}

fn bad(path: &Path, message: impl Into<String>) -> Error {
    Error::PartialFilm {
        path: path.into(),
        message: message.into(),
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.into(),
        source,
    }
}

impl PartialFilm {
    /// The partial film of passes `first_pass ..` (as many as `sums` holds) of a render with
    /// merge key `key` ([`render_key`]).
    pub fn new(key: Vec<(String, String)>, first_pass: u32, sums: FilmSums) -> Result<Self> {
        let end = first_pass.checked_add(sums.passes).ok_or_else(|| {
            Error::InvalidConfig("the partial film's passes run past 2^32".into())
        })?;
        let ranges = if sums.passes > 0 {
            vec![(first_pass, end)]
        } else {
            Vec::new()
        };
        Ok(PartialFilm { key, ranges, sums })
    }

    /// The passes held, as `A..B` ranges separated by commas.
    pub fn passes_text(&self) -> String {
        self.ranges
            .iter()
            .map(|(a, b)| format!("{a}..{b}"))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// Adds `parts` into one film: refused (with the differing entry, or the overlapping
    /// passes, named) unless every key agrees and no pass is in two of them.
    pub fn merge(parts: Vec<PartialFilm>) -> Result<PartialFilm> {
        let mut parts = parts.into_iter();
        let mut out = parts
            .next()
            .ok_or_else(|| Error::InvalidConfig("nothing to merge".into()))?;
        for p in parts {
            if p.key != out.key {
                // The first setting, by name, that differs or that one of them lacks.
                let value = |key: &[(String, String)], k: &str| {
                    key.iter()
                        .find(|(n, _)| n == k)
                        .map_or("(not set)".to_string(), |(_, v)| v.clone())
                };
                let diff = out
                    .key
                    .iter()
                    .chain(&p.key)
                    .find_map(|(k, _)| {
                        let (a, b) = (value(&out.key, k), value(&p.key, k));
                        (a != b).then(|| format!("{k}: {a} against {b}"))
                    })
                    .unwrap_or_else(|| "their settings differ".into());
                return Err(Error::InvalidConfig(format!(
                    "partial films of different renders cannot be merged ({diff})"
                )));
            }
            for &(a, b) in &p.ranges {
                if let Some(&(c, d)) = out.ranges.iter().find(|&&(c, d)| a < d && c < b) {
                    return Err(Error::InvalidConfig(format!(
                        "partial films overlap: passes {}..{} are in both {a}..{b} and {c}..{d}",
                        a.max(c),
                        b.min(d)
                    )));
                }
            }
            out.sums.add(&p.sums)?;
            out.ranges.extend(p.ranges);
            out.ranges.sort_unstable();
            out.ranges.dedup_by(|next, prev| {
                let joins = next.0 == prev.1;
                if joins {
                    prev.1 = next.1;
                }
                joins
            });
        }
        Ok(out)
    }

    /// Writes the partial film to `path`.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let io = io(path);
        let mut w = std::io::BufWriter::new(std::fs::File::create(path).map_err(&io)?);
        let s = &self.sums;
        let mut head = format!("{MAGIC}\n");
        for (k, v) in &self.key {
            head.push_str(&format!("{k}={v}\n"));
        }
        for (a, b) in &self.ranges {
            head.push_str(&format!("passes={a}..{b}\n"));
        }
        head.push_str(&format!(
            "width={}\nheight={}\nsample_passes={}\ntechnique_depth={}\n\n",
            s.width, s.height, s.passes, s.technique_depth
        ));
        w.write_all(head.as_bytes()).map_err(&io)?;
        let mut words = |v: &[u32]| -> std::io::Result<()> {
            w.write_all(&(v.len() as u64).to_le_bytes())?;
            for x in v {
                w.write_all(&x.to_le_bytes())?;
            }
            Ok(())
        };
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
        words(&s.sum).map_err(&io)?;
        words(&s.sq).map_err(&io)?;
        words(&s.aov).map_err(&io)?;
        for v in [&s.loss, &s.techniques] {
            words(&bits(v)).map_err(&io)?;
        }
        w.flush().map_err(io)
    }

    /// Reads a partial film written by [`PartialFilm::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .map_err(io(path))?;
        let not = || bad(path, "not a veach partial film");
        let end = bytes
            .windows(2)
            .position(|w| w == b"\n\n")
            .ok_or_else(not)?;
        let head = std::str::from_utf8(&bytes[..end]).map_err(|_| not())?;
        let mut lines = head.lines();
        if lines.next() != Some(MAGIC) {
            return Err(not());
        }
        let (mut key, mut ranges) = (Vec::new(), Vec::new());
        let (mut width, mut height, mut passes, mut depth) = (None, None, None, None);
        for line in lines {
            let (k, v) = line.split_once('=').ok_or_else(not)?;
            let num = |v: &str| {
                v.parse::<u32>()
                    .map_err(|_| bad(path, format!("bad {k}={v}")))
            };
            match k {
                "passes" => {
                    let (a, b) = v.split_once("..").ok_or_else(not)?;
                    let (a, b) = (num(a)?, num(b)?);
                    if a >= b {
                        return Err(bad(path, format!("empty pass range {v}")));
                    }
                    ranges.push((a, b));
                }
                "width" => width = Some(num(v)?),
                "height" => height = Some(num(v)?),
                "sample_passes" => passes = Some(num(v)?),
                "technique_depth" => depth = Some(num(v)?),
                _ => key.push((k.to_string(), v.to_string())),
            }
        }
        let (Some(width), Some(height), Some(passes), Some(technique_depth)) =
            (width, height, passes, depth)
        else {
            return Err(bad(path, "the header lacks the film's size or passes"));
        };
        let held: u64 = ranges.iter().map(|&(a, b)| u64::from(b - a)).sum();
        if held != u64::from(passes) {
            return Err(bad(path, "its pass ranges do not add up to its passes"));
        }
        let mut rest = &bytes[end + 2..];
        let mut array = || -> Result<Vec<u32>> {
            let short = || bad(path, "the file is cut short");
            let len = rest.get(..8).ok_or_else(short)?;
            let len = u64::from_le_bytes(len.try_into().map_err(|_| short())?);
            let n = usize::try_from(len)
                .ok()
                .and_then(|n| n.checked_mul(4))
                .filter(|&b| b <= rest.len() - 8)
                .ok_or_else(short)?;
            let v = rest[8..8 + n]
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            rest = &rest[8 + n..];
            Ok(v)
        };
        let floats = |v: Vec<u32>| v.into_iter().map(f32::from_bits).collect::<Vec<f32>>();
        let sum = array()?;
        let sq = array()?;
        let aov = array()?;
        let loss = floats(array()?);
        let techniques = floats(array()?);
        let n = width as usize * height as usize;
        let fits = sum.len() == n * crate::film::SUM_WORDS as usize
            && sq.len() == n * crate::film::SQ_WORDS as usize
            && [0, n * crate::film::AOV_WORDS as usize].contains(&aov.len())
            && [0, n * 4].contains(&loss.len())
            && techniques.len()
                == n * 6
                    * crate::film::technique_count(technique_depth) as usize
                    * usize::from(!techniques.is_empty());
        if !fits {
            return Err(bad(path, "its arrays do not fit its image size"));
        }
        Ok(PartialFilm {
            key,
            ranges,
            sums: FilmSums {
                width,
                height,
                passes,
                sum,
                sq,
                aov,
                loss,
                technique_depth,
                techniques,
            },
        })
    }
}
