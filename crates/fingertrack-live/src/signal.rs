//! Ctrl-C (SIGINT; on Windows the console's Ctrl-C and Ctrl-Break) and SIGTERM end a live run
//! cleanly: the first one sets a stop flag that the loops check (UDP reads time out every 100 ms),
//! so every output is finished and the summary printed; a second one ends the process at once
//! (exit status 130). Portable through the `ctrlc` crate.

use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

/// A flag that asks a running loop to finish.
pub type StopFlag = Arc<AtomicBool>;

static FLAG: OnceLock<StopFlag> = OnceLock::new();

/// Routes Ctrl-C and SIGTERM to `flag` (the first call's flag; later calls return it too). Where
/// no handler can be installed, a warning says so and Ctrl-C ends the process the usual way.
pub fn stop_on_signals(flag: StopFlag) -> StopFlag {
    let mut first = false;
    let flag = FLAG
        .get_or_init(|| {
            first = true;
            flag
        })
        .clone();
    if first {
        let handler_flag = Arc::clone(&flag);
        let installed = ctrlc::set_handler(move || {
            if handler_flag.swap(true, Ordering::SeqCst) {
                // The second signal: the user means it.
                std::process::exit(130);
            }
        });
        if let Err(e) = installed {
            eprintln!("warning: cannot handle Ctrl-C ({e}); it will end the process without the summary");
        }
    }
    flag
}
