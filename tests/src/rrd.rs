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
            let chunk =
                re_chunk::Chunk::from_arrow_msg(&arrow).map_err(|e| format!("{}: bad chunk: {e}", path.display()))?;
            *rows.entry(chunk.entity_path().to_string()).or_default() += chunk.num_rows();
        }
    }
    Ok((rows, messages))
}

/// `rerun rrd verify` of the same release (0.36.3): checks the whole file, footer included (a
/// recording whose stream was never closed has none).
pub fn verify(path: &Path) -> Result<(), String> {
    quadvtc_shared::run::rerun_cli::verify(path)
}
