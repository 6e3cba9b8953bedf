//! Reading a rerun recording back with the rerun crates' own decoder (the same 0.36.3 release
//! the viewer writes with): every message must decode; the result is the row count per entity.

use std::collections::BTreeMap;
use std::path::Path;

/// Rows per entity path in the `.rrd` at `path`, and the number of messages read.
pub fn entity_rows(path: &Path) -> Result<(BTreeMap<String, usize>, usize), String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let reader = std::io::BufReader::new(file);
    let mut rows: BTreeMap<String, usize> = BTreeMap::new();
    let mut messages = 0;
    for message in re_log_encoding::DecoderApp::decode_lazy(reader) {
        let message = message.map_err(|e| format!("{}: message {messages} does not decode: {e}", path.display()))?;
        messages += 1;
        if let re_log_types::LogMsg::ArrowMsg(_, arrow) = message {
            let chunk = re_chunk::Chunk::from_arrow_msg(&arrow).map_err(|e| format!("{}: bad chunk: {e}", path.display()))?;
            *rows.entry(chunk.entity_path().to_string()).or_default() += chunk.num_rows();
        }
    }
    Ok((rows, messages))
}

/// `rerun rrd verify` of the same release (0.36.3): checks the whole file, footer included (a
/// recording whose stream was never closed has none).
pub fn verify(path: &Path) -> Result<(), String> {
    let scratch = std::env::temp_dir().join("quadvtc-rerun-cli");
    let version = std::process::Command::new("rerun")
        .arg("--version")
        .env("CI", "1")
        .env("XDG_CONFIG_HOME", &scratch)
        .env("XDG_DATA_HOME", &scratch)
        .output()
        .map_err(|e| format!("the rerun CLI is not installed ({e}); run scripts/install-rerun-cli.sh"))?;
    let version = String::from_utf8_lossy(&version.stdout).into_owned();
    if !version.contains("rerun-cli 0.36.3") {
        return Err(format!("rerun CLI 0.36.3 needed, found '{}'; run scripts/install-rerun-cli.sh", version.trim()));
    }
    let out = std::process::Command::new("rerun")
        .args(["rrd", "verify"])
        .arg(path)
        .env("CI", "1")
        .env("XDG_CONFIG_HOME", &scratch)
        .env("XDG_DATA_HOME", &scratch)
        .output()
        .map_err(|e| format!("rerun rrd verify: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!("rerun rrd verify {}: {}{}", path.display(), String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
    }
}
