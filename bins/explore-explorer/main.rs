//! `explore-explorer`: the explorer node as its own process (see PROTOCOL.md for its keys).

fn main() -> std::process::ExitCode {
    explore::transport::node_main(explore::transport::ExplorerChain::new)
}
