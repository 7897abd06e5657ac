//! The `cogniplan` command line: see `cogniplan --help`.

mod cli;

fn main() -> std::process::ExitCode {
    match cli::main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", message(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes, joined by ": ", leaving out a cause whose text the message already
/// holds (library errors such as "cannot read P: {io error}" print their source and also expose
/// it, so `{e:#}` would say it twice).
fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        // "loading map P" then "P: no free cell": the cause repeats the end of the message.
        let text = overlap(&out, &text)
            .map_or(text.as_str(), |n| &text[n..])
            .trim_start_matches(": ");
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(text);
    }
    out
}

/// The length of the longest start of `next` that ends `prev` at a word boundary and is
/// followed by ": " in `next` (so "P: reason" after "... P" drops its "P").
fn overlap(prev: &str, next: &str) -> Option<usize> {
    next.match_indices(": ")
        .map(|(i, _)| i)
        .filter(|&i| {
            let head = &next[..i];
            !head.is_empty()
                && prev.ends_with(head)
                && prev[..prev.len() - head.len()]
                    .chars()
                    .last()
                    .is_none_or(|c| c == ' ')
        })
        .max()
}

#[cfg(test)]
mod tests {
    use super::message;

    #[test]
    fn a_cause_already_in_the_message_is_not_repeated() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let e = anyhow::Error::new(cogniplan::map::MapError::Io {
            path: "a.png".into(),
            source: io,
        })
        .context("loading belief a.png");
        assert_eq!(
            message(&e),
            "loading belief a.png: cannot read a.png: No such file"
        );
        let plain = anyhow::anyhow!("inner").context("outer");
        assert_eq!(message(&plain), "outer: inner");
        let path =
            anyhow::anyhow!("m/a.png: the map has no free cell").context("loading map m/a.png");
        assert_eq!(
            message(&path),
            "loading map m/a.png: the map has no free cell"
        );
        // Only a whole word at the end counts.
        let part = anyhow::anyhow!("a.png: bad").context("loading map m/a.png");
        assert_eq!(message(&part), "loading map m/a.png: a.png: bad");
    }
}
