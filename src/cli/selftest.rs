//! `dioptra selftest`: the conformance core on this machine's Vulkan device,
//! validation on; each check printed with its figure, a non-zero exit when any fails.

use crate::selftest::{self, Report};
use anyhow::{bail, Context, Result};
use clap::Args;
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct SelftestArgs {
    /// Pick the Vulkan device whose name contains this.
    #[arg(long)]
    pub device: Option<String>,
    /// Also write the report as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn run(a: &SelftestArgs) -> Result<()> {
    if let Some(p) = &a.json {
        check_json_path(p)?;
    }
    let report = selftest::run_all(
        a.device.clone(),
        |device, api, driver| {
            println!("dioptra selftest on {device} (Vulkan {api}, driver {driver}), validation on");
        },
        |c| {
            println!("{c}");
            let _ = std::io::stdout().flush();
        },
    )?;
    let failed = report.checks.iter().filter(|c| !c.passed).count();
    println!(
        "{} of {} checks passed in {:.1} s",
        report.checks.len() - failed,
        report.checks.len(),
        report.total_s
    );
    if let Some(p) = &a.json {
        write_json(p, &report)?;
    }
    if failed > 0 {
        bail!(
            "selftest: {failed} of {} checks failed",
            report.checks.len()
        );
    }
    Ok(())
}

/// Before any GPU work: the file's folder must exist, and the file must not be a folder.
fn check_json_path(p: &Path) -> Result<()> {
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        bail!(
            "--json {}: folder {} does not exist",
            p.display(),
            parent.display()
        );
    }
    if p.is_dir() {
        bail!("--json {}: is a folder", p.display());
    }
    Ok(())
}

/// Written whole or not at all: a temporary file beside it, then renamed.
fn write_json(p: &Path, report: &Report) -> Result<()> {
    let mut bytes = serde_json::to_vec_pretty(report)?;
    bytes.push(b'\n');
    let tmp = p.with_extension("json.partial");
    std::fs::write(&tmp, &bytes).with_context(|| format!("--json {}: writing", p.display()))?;
    std::fs::rename(&tmp, p).with_context(|| format!("--json {}: writing", p.display()))?;
    Ok(())
}
