//! `morphwing info`: what a bag holds, as `ros2 bag info` prints it (files, size, duration,
//! start and end, message count per topic with type and serialization format, services), then
//! the QoS per topic (offered, and what the player will use), chunk compression, whether each
//! file is indexed, and any damage found. Works on bag directories with or without
//! metadata.yaml, single `.mcap` files, recovered bags and crashed or damaged ones: what is
//! readable is reported, and each problem with its file and byte offset.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use morphwing_bag::BagInfo;

use crate::PlayerError;

/// Options of `morphwing info`.
#[derive(Debug, Clone, clap::Args)]
pub struct InfoArgs {
    /// The bag: a bag directory or an .mcap file.
    pub bag: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// A progress bar on stderr for scanning a bag whose files have no intact summary (hidden when
/// stderr is not a terminal).
pub(crate) fn scan_progress(path: &Path) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(0);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {bytes}/{total_bytes} ({eta})")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(format!("scanning {}", path.display()));
    Some(bar)
}

/// The information of a bag.
pub fn bag_info(path: &Path) -> Result<BagInfo, PlayerError> {
    let bar = scan_progress(path);
    let cb = bar.clone().map(|b| {
        Arc::new(move |done: u64, total: u64| {
            b.set_length(total);
            b.set_position(done);
        }) as morphwing_bag::reader::Progress
    });
    let r = crate::source::open_bag(path, cb);
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let r = r?;
    let mut info = BagInfo::from_reader(&r);
    let add = |p: String, info: &mut BagInfo| {
        if !info.problems.contains(&p) {
            info.problems.push(p);
            info.needs_recovery = true;
        }
    };
    // An intact summary says nothing about the chunks it indexes: read every one (decompress,
    // CRC, records), as playback would, so that damage inside the data section is reported too.
    let bar = scan_progress(path);
    if let Some(b) = &bar {
        b.set_message(format!("verifying {}", path.display()));
    }
    let mut it = r.messages(&morphwing_bag::reader::MessageFilter::all());
    let mut n = 0u64;
    while let Some(m) = it.next() {
        if let Err(e) = m {
            add(e.to_string(), &mut info);
        }
        n += 1;
        if let Some(b) = &bar
            && n.is_multiple_of(4096)
        {
            b.set_length(it.bytes_total());
            b.set_position(it.bytes_read());
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(info)
}

/// Prints the information of a bag to `out`. A bag with problems (damage, no intact summary, a
/// metadata.yaml that disagrees with the files) is still reported in full; the command then
/// returns [`PlayerError::Damaged`] listing the problems, so scripts see a non-zero exit.
pub fn run_info(args: InfoArgs, out: &mut dyn Write) -> Result<(), PlayerError> {
    let info = bag_info(&args.bag)?;
    let text = if args.json {
        info.to_json() + "\n"
    } else {
        info.to_text()
    };
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| PlayerError::Io {
            path: PathBuf::from("<stdout>"),
            op: "writing".into(),
            source: e,
        })?;
    if !info.problems.is_empty() {
        return Err(PlayerError::Damaged {
            input: args.bag.display().to_string(),
            done: "reported".into(),
            problems: info.problems.clone(),
        });
    }
    Ok(())
}
