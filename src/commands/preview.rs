//! `solidtex preview MESH -o FILE.png`: a shaded software rendering, and the `--preview` picture
//! of `run` and `texture`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use solidtex_mesh::Mesh;
use solidtex_mesh::atomic_file::Prepared;
use solidtex_preview::{
    ColorMode, Image, PreviewParams, prepare_png, render, signed_distances, write_png,
};

use super::Outcome;
use crate::cli::PreviewCmdArgs;
use crate::config::{PreviewOptions, Probe, check_png_path, check_writable, same_file};
use crate::mesh_io::{STDIN, read_mesh};
use crate::ui;

/// Smallest and largest finite value, as the renderer scales the displacement colours.
fn finite_range(values: &[f32]) -> Option<[f32; 2]> {
    values
        .iter()
        .filter(|v| v.is_finite())
        .fold(None, |r, &v| match r {
            None => Some([v, v]),
            Some([lo, hi]) => Some([lo.min(v), hi.max(v)]),
        })
}

pub fn run(args: &PreviewCmdArgs) -> Result<Outcome> {
    // Everything that needs no mesh is refused first.
    check_png_path(&args.output)?;
    check_writable("preview", &args.output, Probe::CreateFile)?;
    if args.mesh == Path::new(STDIN) && args.reference.as_deref() == Some(Path::new(STDIN)) {
        bail!(
            "the mesh and --reference cannot both come from standard input (`-`): give one of them as a file"
        );
    }
    for input in std::iter::once(&args.mesh).chain(args.reference.as_ref()) {
        if same_file(input, &args.output) {
            bail!(
                "refusing to write the preview over the input file {} (give another -o FILE.png)",
                crate::config::input_name(input)
            );
        }
    }
    let params = PreviewOptions {
        view: args.view.clone(),
        size: args.size.clone(),
        color: args.color.clone(),
    }
    .params("--")?;
    match (params.color, &args.reference) {
        (ColorMode::Displacement, None) => bail!(
            "--color displacement needs --reference MESH (the untextured part): the colour is the signed distance from it"
        ),
        (ColorMode::Displacement, Some(_)) | (_, None) => {}
        (_, Some(_)) => bail!("--reference is used only with --color displacement"),
    }

    let mesh = read_mesh(&args.mesh)?;
    let scalars = match &args.reference {
        Some(reference) => {
            let base = read_mesh(reference)?;
            // Signed by the closest feature's pseudo-normal, so a point beside an edge or
            // corner of the reference is not drawn as inside it (audit14 B7).
            Some(signed_distances(&mesh.positions, &base))
        }
        None => None,
    };
    let image = render(&mesh, &params, scalars.as_deref())
        .with_context(|| format!("cannot render {}", args.mesh.display()))?;
    write_png(&args.output, &image)?;
    if args.quiet {
        return Ok(Outcome::Success);
    }
    ui::note(&format!(
        "wrote {} ({}×{}, {} view, {} triangles)",
        args.output.display(),
        params.width,
        params.height,
        params.view,
        mesh.triangles.len()
    ));
    // The picture has no legend: say what its colours mean in mm.
    if let Some(values) = &scalars
        && let Some([lo, hi]) = params.color_range.or_else(|| finite_range(values))
    {
        ui::note(&format!(
            "colour scale: dark purple {lo:+.3} mm … yellow {hi:+.3} mm (signed distance from {}, outward positive)",
            crate::mesh_io::display_name(args.reference.as_deref().unwrap_or(Path::new("")))
        ));
    }
    Ok(Outcome::Success)
}

/// Renders `mesh` for a `--preview` file, before any output is written.
pub fn render_result(mesh: &Mesh, params: &PreviewParams) -> Result<Image> {
    render(mesh, params, None).context("cannot render the preview")
}

/// Writes a rendered `--preview` picture into a temporary beside `path`, to be committed with
/// the mesh it shows.
pub fn prepare_result(path: &Path, image: &Image) -> Result<Prepared> {
    Ok(prepare_png(path, image)?)
}
