//! The `cairn` binary: everything lives in the library; this only hands over the process.

fn main() -> std::process::ExitCode {
    cairn::cli::main()
}
