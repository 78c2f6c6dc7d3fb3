# A GitLab CI job: complete every clip of the asset library with TWTR, fail on bad files or
# broken quality gates, and show one test case per file in the merge request (JUnit report).
complete-animations:
  image: python:3.11
  script:
    - pip install tweenkit
    - tweenkit check assets/animation/ --junit preflight.xml
    - >
      tweenkit complete assets/animation/ -o build/animation/ --every 10 --jobs 4
      --summary build/tweenkit-summary.json --junit build/tweenkit.xml
      --fail-on "keyframe_error_deg>0" --fail-on "foot_sliding>2.0"
  artifacts:
    when: always
    paths: [build/animation/, build/tweenkit-summary.json]
    reports:
      junit: [preflight.xml, build/tweenkit.xml]
