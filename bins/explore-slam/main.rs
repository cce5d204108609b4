//! `explore-slam`: the slam node as its own process (see PROTOCOL.md for its keys).

fn main() -> std::process::ExitCode {
    explore::transport::node_main(explore::transport::SlamChain::new)
}
