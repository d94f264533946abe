//! Running the pinned netconvert binary on a scene's plain XML.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use crate::GenError;

/// netconvert warnings that do not change the network a vehicle drives on. Anything else
/// fails validation: a warning about shapes, connections or signals means the net is not
/// the one the recipe intended.
const HARMLESS_WARNINGS: &[&str] = &[
    // Both printed only when SUMO_HOME is unset; we set it, but keep them harmless.
    "Environment variable SUMO_HOME",
];

/// What one netconvert call produced.
#[derive(Debug, Clone, PartialEq)]
pub struct NetconvertRun {
    /// Warnings that matter (see [`HARMLESS_WARNINGS`]).
    pub warnings: Vec<String>,
    pub seconds: f64,
}

/// Builds `dir/scene.net.xml` from `scene.nod.xml`, `scene.edg.xml` and, when present,
/// `scene.con.xml`. The output's header comment (date, paths) is removed so the same
/// inputs give byte-identical files.
pub fn build_net(
    netconvert: &Path,
    sumo_home: &Path,
    dir: &Path,
    extra_args: &[String],
    scene: &str,
) -> Result<NetconvertRun, GenError> {
    let mut command = Command::new(netconvert);
    command.current_dir(dir).env("SUMO_HOME", sumo_home).args([
        "-n",
        "scene.nod.xml",
        "-e",
        "scene.edg.xml",
    ]);
    if dir.join("scene.con.xml").is_file() {
        command.args(["-x", "scene.con.xml"]);
    }
    command
        .args([
            "-o",
            "scene.net.xml",
            "--no-turnarounds",
            "true",
            "--offset.disable-normalization",
            "true",
        ])
        .args(extra_args);
    let started = Instant::now();
    let output = command.output().map_err(|e| GenError::Netconvert {
        scene: scene.to_owned(),
        message: format!("cannot run {}: {e}", netconvert.display()),
    })?;
    let seconds = started.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() {
        return Err(GenError::Netconvert {
            scene: scene.to_owned(),
            message: stderr.trim().to_owned(),
        });
    }
    let warnings = stderr
        .lines()
        .filter(|l| l.starts_with("Warning"))
        .filter(|l| !HARMLESS_WARNINGS.iter().any(|h| l.contains(h)))
        .map(str::to_owned)
        .collect();
    let net_path = dir.join("scene.net.xml");
    let text = std::fs::read_to_string(&net_path).map_err(|e| GenError::io(&net_path, e))?;
    std::fs::write(&net_path, strip_header_comment(&text))
        .map_err(|e| GenError::io(&net_path, e))?;
    Ok(NetconvertRun { warnings, seconds })
}

/// Removes the first XML comment (netconvert's "generated on …" block and its options).
pub fn strip_header_comment(text: &str) -> String {
    match (text.find("<!--"), text.find("-->")) {
        (Some(start), Some(end)) if end > start => {
            let mut rest = &text[end + 3..];
            rest = rest.strip_prefix('\n').unwrap_or(rest);
            format!("{}{}", &text[..start], rest)
        }
        _ => text.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_comment_goes_and_the_rest_stays() {
        let text = "<?xml?>\n\n<!-- generated on 2026\n options -->\n\n<net/>\n";
        assert_eq!(strip_header_comment(text), "<?xml?>\n\n\n<net/>\n");
        assert_eq!(strip_header_comment("<net/>"), "<net/>");
    }
}
