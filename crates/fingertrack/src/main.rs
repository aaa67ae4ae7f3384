fn main() {
    let cli = fingertrack::run::parse();
    if let Err(e) = fingertrack::run::run(cli) {
        eprintln!("fingertrack: error: {e}");
        std::process::exit(fingertrack::exit_status());
    }
}
