//! The `solidtex` command line.

fn main() -> anyhow::Result<()> {
    anyhow::bail!("solidtex: no command implemented yet")
}
