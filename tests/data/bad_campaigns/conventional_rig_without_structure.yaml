# expect: rig.kind = 'conventional': cannot run this procedure: the conventional rig has no motors
# line: 6
# procedures: project
name: bad
rig:
  kind: conventional
steps:
  - name: identification
    procedure: delay_identification
