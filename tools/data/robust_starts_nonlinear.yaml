# Starting points for fcu-tune --robust on the nonlinear plant (--also-from), where the start of
# the --all run (the nonlinear set) ends at a local point that fails a corner:
#   PD roll: the robust PD pitch gains (I_x = I_y: the same axis to first order);
#   PD z and PID z: the state feedback K = (54.538, 13.2375) of the robust LQR z entry (an LQR
#   on z is a PD on z and ż: Kp = K1, Kd = K2; Ki 0), which meets all four corners;
#   P-LQR z: the robust LQR z entry itself (P-LQR with Kp 0 is that LQR).
# Every other entry is that of gains_robust_nonlinear.yaml after its --all run.
name: robust_starts
plant: nonlinear
prefilter: true
laws:
  PID:
    roll:
      Kd: 0.09659509571512814
      Ki: 1.7401444868392347e-18
      Kp: 0.7467727959229878
      deriv_filter_radps: 200.0
    pitch:
      Kd: 0.09690287496876736
      Ki: 5.8461891633586406e-15
      Kp: 0.7489180185323033
      deriv_filter_radps: 200.0
    yaw:
      Kd: 1.4012392903651516
      Ki: 0.057495931038705796
      Kp: 9.424348133454364
      deriv_filter_radps: 200.0
    z:
      Kd: 13.237532009962797
      Ki: 0.0
      Kp: 54.538006333841835
      deriv_filter_radps: 200.0
  PD:
    roll:
      Kd: 0.09588707636652455
      Kp: 0.7419529576893349
      deriv_filter_radps: 200.0
    pitch:
      Kd: 0.09588707636652455
      Kp: 0.7419529576893349
      deriv_filter_radps: 200.0
    yaw:
      Kd: 1.3984674954862646
      Kp: 9.406077122153347
      deriv_filter_radps: 200.0
    z:
      Kd: 13.237532009962797
      Kp: 54.538006333841835
      deriv_filter_radps: 200.0
  LQR:
    roll:
      Q_diag:
      - 1.6194565969215018
      - 0.013050396892006965
      R: 1.0
    pitch:
      Q_diag:
      - 1.5967247454380258
      - 0.01288022150616017
      R: 1.0
    yaw:
      Q_diag:
      - 79.92075869675713
      - 0.898468301595743
      R: 1.0
    z:
      Q_diag:
      - 2974.394134870173
      - 44.34103851356931
      R: 1.0
  P-LQR:
    roll:
      Kp: 0.035444929228744135
      Q_diag:
      - 1.5337355177230692
      - 0.013408807324574567
      R: 1.0
    pitch:
      Kp: 0.03545946064666864
      Q_diag:
      - 1.496384501998103
      - 0.01308063300679872
      R: 1.0
    yaw:
      Kp: 0.75056966122507
      Q_diag:
      - 68.08175798567805
      - 1.0100448487211307
      R: 1.0
    z:
      Kp: 0.0
      Q_diag:
      - 2974.394134870173
      - 44.34103851356931
      R: 1.0
  PD-LQR:
    roll:
      Kd: -0.2505846689259107
      Kp: 0.009053415126814533
      Q_diag:
      - 2.874487104701043
      - 0.1571434833491905
      R: 1.0
      deriv_filter_radps: 200.0
    pitch:
      Kd: -0.20735957033991007
      Kp: -0.031221719998584783
      Q_diag:
      - 2.792260281032882
      - 0.11806072085024058
      R: 1.0
      deriv_filter_radps: 200.0
    yaw:
      Kd: 0.12472154730712275
      Kp: 0.7650450422739449
      Q_diag:
      - 67.54594686571676
      - 0.6284776829336659
      R: 1.0
      deriv_filter_radps: 200.0
    z:
      Kd: 1.1170407377239575
      Kp: 16.93042024539817
      Q_diag:
      - 1399.437344973589
      - 55.85397192750602
      R: 1.0
      deriv_filter_radps: 200.0
  PD2-LQR:
    roll:
      Kd1: 0.00861521303867201
      Kd2: 0.0016101864046667994
      Kp: 0.036456584992279016
      Q_diag:
      - 2.673422285842704
      - 0.010963923998121527
      R: 1.0
      deriv_filter_radps: 200.0
    pitch:
      Kd1: 0.008615075236241656
      Kd2: 0.001609583668865993
      Kp: 0.0364562578951365
      Q_diag:
      - 2.67046150038257
      - 0.010954738810364064
      R: 1.0
      deriv_filter_radps: 200.0
    yaw:
      Kd1: 0.09021366677390563
      Kd2: 0.067353633595668
      Kp: 0.7957023746904651
      Q_diag:
      - 441.64378144068957
      - 5.851719713459456
      R: 1.0
      deriv_filter_radps: 200.0
    z:
      Kd1: 1.9323136727102403
      Kd2: 1.2065528559311383
      Kp: 13.776745406572738
      Q_diag:
      - 52004.105640433154
      - 1682.0679748395075
      R: 1.0
      deriv_filter_radps: 200.0
