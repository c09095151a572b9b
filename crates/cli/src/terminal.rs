//! What the CLI prints on a terminal: notes and warnings, counts with their
//! plurals, names made safe to print; and the environment a GPU run needs.

/// Prints `notes` ("note: ..." and "warning: ...") on stderr; with
/// `quiet`, the warnings only.
pub(crate) fn print_notes(notes: &[String], quiet: bool) {
    for n in notes {
        if !quiet || n.starts_with("warning") {
            eprintln!("{n}");
        }
    }
}

/// `s` safe to print on a terminal: control characters (other than line
/// breaks and tabs) and the bidirectional overrides that can make text
/// read other than it is, as `\u{..}` escapes.
pub(crate) fn printable(s: &str) -> std::borrow::Cow<'_, str> {
    let bad = |c: char| {
        (c.is_control() && c != '\n' && c != '\t')
            || matches!(c, '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
    };
    if !s.chars().any(bad) {
        return s.into();
    }
    s.chars()
        .map(|c| {
            if bad(c) {
                c.escape_unicode().to_string()
            } else {
                c.to_string()
            }
        })
        .collect::<String>()
        .into()
}

/// `n` and `word`, plural unless `n` is 1: "1 light", "2 lights".
pub(crate) fn count(n: usize, word: &str) -> String {
    if n == 1 {
        format!("1 {word}")
    } else {
        format!("{n} {word}s")
    }
}

/// Vulkan's loaders and Mesa want `XDG_RUNTIME_DIR` and complain on stderr
/// without it (a cluster job, a container): give them a private one.
pub(crate) fn private_runtime_dir() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::DirBuilderExt;
        // SAFETY: getuid has no preconditions.
        let uid = unsafe { libc::getuid() };
        let dir = std::env::temp_dir().join(format!("lightmesh-runtime-{uid}"));
        // Made now or before by this user, and private: else left alone.
        let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
        let ours = std::fs::metadata(&dir).is_ok_and(|m| {
            use std::os::unix::fs::MetadataExt;
            m.is_dir() && m.uid() == uid && m.mode() & 0o077 == 0
        });
        if ours {
            // SAFETY: called from `main` before any other thread starts.
            unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
        }
    }
}
