# A GitHub Actions workflow: the asset library spread over a 4-machine matrix with --shard
# (each file lands in the same shard on every run), re-runs skip what is up to date.
name: animations
on: [push]
jobs:
  complete:
    runs-on: ubuntu-latest
    strategy:
      matrix:
        shard: [1, 2, 3, 4]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      - run: pip install tweenkit
      - uses: actions/cache@v4
        with: {path: build/animation, key: "animation-${{ matrix.shard }}-${{ github.sha }}", restore-keys: "animation-${{ matrix.shard }}-"}
      - run: >
          tweenkit complete assets/animation/ -o build/animation/ --every 10
          --shard ${{ matrix.shard }}/4 --skip-existing
          --summary summary-${{ matrix.shard }}.json --junit junit-${{ matrix.shard }}.xml
          --fail-on "foot_sliding>2.0"
      - uses: actions/upload-artifact@v4
        if: always()
        with: {name: "tweenkit-${{ matrix.shard }}", path: "summary-${{ matrix.shard }}.json\njunit-${{ matrix.shard }}.xml\nbuild/animation"}
