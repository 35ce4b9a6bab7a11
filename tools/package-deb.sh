#!/usr/bin/env bash
# Builds the Debian package, target/debian/kaspar-teach_<version>-1_amd64.deb, and prints its path:
# - cargo-deb 3 and mdBook, installed with `cargo install` when missing (into ~/.cargo/bin);
# - the guide's HTML (mdbook build docs/guide), installed as /usr/share/doc/kaspar-teach/guide/;
# - the program with the release profile (the one the guide's performance figures are measured with) and the
#   `packaged` feature, which gives it the installed layout wherever it runs (src/places.rs);
# - the manual pages and the shells' completions, made by the program just built from its own command
#   definitions (`kaspar-teach package-files`), so that they say what `--help` says;
# - the package, from Cargo.toml's [package.metadata.deb], with `cargo deb --no-build`.
# The system packages it needs (dpkg-dev, for the Depends of the linked libraries) come with
# tools/setup-debian.sh. Environment: CARGO_TARGET_DIR as cargo has it.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! cargo deb --version 2>/dev/null | grep -q '^cargo-deb 3\.'; then
  echo "== cargo install cargo-deb (3.x)" >&2
  cargo install cargo-deb --locked --version '^3'
fi
if ! mdbook --version 2>/dev/null | grep -q '^mdbook v0\.5\.'; then
  echo "== cargo install mdbook (0.5)" >&2
  cargo install mdbook --locked --version '^0.5' --no-default-features --features search
fi

echo "== mdbook build docs/guide" >&2
mdbook build docs/guide

echo "== cargo build --release --features packaged" >&2
start=$SECONDS
cargo build --release --locked --features packaged
echo "built in $((SECONDS - start)) s" >&2

target=${CARGO_TARGET_DIR:-target}
files=$target/release/package-files
rm -rf "$files"
"$target/release/kaspar-teach" package-files --out "$files" >&2
gzip -9n "$files"/man/*.1

echo "== cargo deb --no-build" >&2
cargo deb --no-build --locked
