//! `veach merge`: partial films of disjoint pass ranges into one image.

use anyhow::{Result, bail};
use std::path::PathBuf;
use veach::film::Aov;
use veach::partial::PartialFilm;

#[derive(clap::Args)]
pub struct MergeArgs {
    /// Partial films (.vfilm) written by `veach render --passes` or `--part`.
    #[arg(required = true)]
    partials: Vec<PathBuf>,
    /// Output: an image (.exr, with --aovs also the AOV channels, or .png), or a .vfilm
    /// partial film to merge further.
    #[arg(short, long)]
    output: PathBuf,
    /// The AOVs to write as EXR channels (as for `veach render --aovs`; albedo, normal and
    /// depth need partial films rendered with them).
    #[arg(long)]
    aovs: Option<String>,
    /// Exposure multiplier for PNG output.
    #[arg(long, default_value_t = 1.0)]
    exposure: f32,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
}

pub fn run(args: &MergeArgs) -> Result<()> {
    let ext = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let aovs = match &args.aovs {
        Some(list) => Aov::parse_list(list)?,
        None => Vec::new(),
    };
    match ext.as_deref() {
        Some("exr" | "vfilm") => {}
        Some("png") if aovs.is_empty() => {}
        Some("png") => bail!("--aovs: AOVs are written as EXR channels: use a .exr output"),
        _ => bail!(
            "output {}: use a .exr, .png or .vfilm file name",
            args.output.display()
        ),
    }
    let parts = args
        .partials
        .iter()
        .map(PartialFilm::load)
        .collect::<veach::Result<Vec<_>>>()?;
    let merged = PartialFilm::merge(parts)?;
    if ext.as_deref() == Some("vfilm") {
        merged.save(&args.output)?;
    } else {
        let film = merged.sums.image();
        let sobol = merged
            .key
            .iter()
            .any(|(k, v)| k == "sampler" && v == "sobol");
        crate::render::note_sobol_variance(sobol, &aovs);
        if aovs.is_empty() {
            film.mean.save(&args.output, args.exposure)?;
        } else {
            film.save_exr_with(&args.output, &aovs)?;
        }
    }
    if !args.quiet {
        eprintln!(
            "{}: {} partial films, passes {} ({} spp)",
            args.output.display(),
            args.partials.len(),
            merged.passes_text(),
            merged.sums.passes
        );
    }
    Ok(())
}
