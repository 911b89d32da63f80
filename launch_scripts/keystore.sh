#!/usr/bin/env bash
# keystore.sh DIR [--days N] [--enclaves "/ /sim ..."]
#
# Makes an SROS2-layout keystore in DIR with openssl only (SROS2's own `ros2 security` tool
# is not on PyPI), for the nodes' DDS Security (README "A secured domain"):
#
#   DIR/public/identity_ca.cert.pem, permissions_ca.cert.pem   the two CAs (EC prime256v1)
#   DIR/private/identity_ca.key.pem, permissions_ca.key.pem    their keys (keep them secret)
#   DIR/enclaves/governance.xml, governance.p7s                 the domain's rules, signed
#   DIR/enclaves/<enclave>/                                     one per enclave:
#       cert.pem, key.pem          the enclave's identity (CN=pioneer_enclave_<name>)
#       permissions.xml, .p7s      what it may publish and subscribe, signed
#       identity_ca.cert.pem, permissions_ca.cert.pem, governance.p7s   links to the above
#
# Enclaves: `/` (the files directly in DIR/enclaves, as rcl looks up the root enclave), which
# every node may use (the whole node set's topics), and one per node with exactly its own
# topics and services: /sim /sonar /odometry /velocity_controller /policy_executor
# /goal_sender /q_trainer /recorder /viz. A node picks one with `--ros-args --enclave /sim`
# or ROS_SECURITY_ENCLAVE_OVERRIDE; run it with
#   ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce ROS_SECURITY_KEYSTORE=DIR
#
# Topic names in the permissions are the DDS names ROS 2 uses: `rt/<topic>` for a topic,
# `rq/<service>Request` and `rr/<service>Reply` for a service, plus `ros_discovery_info`,
# `rt/rosout`, `rt/parameter_events` and `rt/clock` for every enclave, and each node's own
# services `rq/<node>/*` (parameters, type description, e.g. /sim/reset), as SROS2's
# default policies grant. They are for the default names: a node that is remapped or put in
# a namespace needs a keystore made for those names (or the root enclave's wildcards).
#
#   --days N      certificates and permissions valid for N days from now (default 3650)
#   --enclaves L  only these enclaves (space-separated names; default all of the above)
# Refuses a DIR that already holds a keystore. Exit 2 on bad arguments, 1 if openssl fails.
set -euo pipefail

log() { echo "keystore.sh: $*" >&2; }

dir="" days=3650
all_enclaves="/ /sim /sonar /odometry /velocity_controller /policy_executor /goal_sender /q_trainer /recorder /viz"
enclaves=$all_enclaves
while (($#)); do
  case $1 in
    --days|--enclaves)
      (($# >= 2)) || { log "$1 needs a value (see --help)"; exit 2; } ;;&
    --days) days=$2; shift 2 ;;
    --enclaves) enclaves=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) log "unknown option '$1' (see --help)"; exit 2 ;;
    *) [[ -z $dir ]] || { log "one DIR only ('$dir' and '$1' given)"; exit 2; }
       dir=$1; shift ;;
  esac
done
[[ -n $dir ]] || { log "usage: keystore.sh DIR [--days N] [--enclaves \"/ /sim ...\"]"; exit 2; }
[[ $days =~ ^[1-9][0-9]{0,5}$ ]] || { log "--days '$days': expected a whole number of days, 1 to 999999"; exit 2; }
for e in $enclaves; do
  [[ " $all_enclaves " == *" $e "* ]] ||
    { log "--enclaves: unknown enclave '$e' (known: $all_enclaves)"; exit 2; }
done
command -v openssl >/dev/null || { log "openssl not found on PATH"; exit 1; }
if [[ -e $dir/enclaves/governance.p7s ]]; then
  log "$dir already holds a keystore (enclaves/governance.p7s); remove it or choose another DIR"
  exit 2
fi
mkdir -p "$dir/public" "$dir/private" "$dir/enclaves" ||
  { log "cannot create $dir"; exit 1; }
dir=$(cd "$dir" && pwd)
pub=$dir/public priv=$dir/private
chmod 700 "$priv"

ssl() { openssl "$@" 2>"$dir/.openssl.err" || { log "openssl $1 failed: $(head -c 400 "$dir/.openssl.err")"; exit 1; }; }

# The two certificate authorities (DDS Security §9.3.1: identity and permissions).
for ca in identity_ca permissions_ca; do
  ssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \
    -keyout "$priv/$ca.key.pem" -out "$pub/$ca.cert.pem" -days "$days" \
    -subj "/CN=pioneer_$ca" -sha256
done
chmod 600 "$priv"/*.key.pem

sign() { # sign IN.xml OUT.p7s: S/MIME signed by the permissions CA, as SROS2 does
  ssl smime -sign -text -in "$1" -out "$2" \
    -signer "$pub/permissions_ca.cert.pem" -inkey "$priv/permissions_ca.key.pem"
}

# Governance (DDS Security §9.4.1.2), SROS2's default: only authenticated participants
# with permissions join; discovery and liveliness encrypted; every topic access-controlled
# and encrypted, RTPS messages signed.
cat > "$dir/enclaves/governance.xml" <<'EOF'
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>232</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
sign "$dir/enclaves/governance.xml" "$dir/enclaves/governance.p7s"

# What each enclave publishes (P) and subscribes (S), as ROS names; `srv:NAME` serves the
# service NAME (subscribes its requests, publishes its replies), `cli:NAME` calls it.
# Every node also serves its own `/<node>/*` services (parameters, type description).
topics() {
  case $1 in
    /) echo "P /* S /* srv:/* cli:/*" ;;
    /sim) echo "P /clock P /wheel_states P /sonar/echo P /ground_truth/odom P /bumper P /map
                P /tf_static P /arm/joint_states P /arm/target P /arm/contact
                S /motor_cmd S /arm/joint_velocity_cmd" ;;
    /sonar) echo "P /sonar/range_* P /tf_static S /sonar/echo" ;;
    /odometry) echo "P /odom P /tf S /wheel_states" ;;
    /velocity_controller) echo "P /motor_cmd S /cmd_vel S /cmd_vel_stamped S /odom" ;;
    /policy_executor) echo "P /cmd_vel P /cmd_vel_stamped P /executor/status P /executor/path
                P /executor/sensed_map P /arm/joint_velocity_cmd
                S /odom S /ground_truth/odom S /sonar/range_* S /goal_pose S /bumper
                S /arm/contact S /arm/joint_states S /arm/target cli:/sim/reset" ;;
    /goal_sender) echo "P /goal_pose S /executor/status S /ground_truth/odom S /bumper" ;;
    /q_trainer) echo "P /trainer/progress P /cmd_vel S /odom S /bumper S /map
                cli:/sim/set_pose cli:/odometry/set_pose" ;;
    /recorder) echo "P /* S /*" ;;
    /viz) echo "P /viz/markers S /*" ;;
  esac
}

xml_topics() { # xml_topics NAME...: <topic> elements
  local t
  for t in "$@"; do printf '            <topic>%s</topic>\n' "$t"; done
}

permissions() { # permissions ENCLAVE SUBJECT: the permissions XML (DDS Security §9.4.1.3)
  local enclave=$1 subject=$2 node=${1#/} pubs=() subs=() w kind name
  # SROS2's defaults for every participant.
  pubs+=(ros_discovery_info rt/rosout rt/parameter_events)
  subs+=(ros_discovery_info rt/clock rt/parameter_events)
  if [[ -n $node ]]; then
    subs+=("rq/$node/*Request"); pubs+=("rr/$node/*Reply")
  fi
  set -f
  local words=($(topics "$enclave"))
  set +f
  for ((i = 0; i < ${#words[@]}; i++)); do
    w=${words[i]}
    case $w in
      P|S) kind=$w; i=$((i + 1)); name=${words[i]#/}
           if [[ $kind == P ]]; then pubs+=("rt/$name"); else subs+=("rt/$name"); fi ;;
      srv:*) name=${w#srv:/}; subs+=("rq/${name}Request"); pubs+=("rr/${name}Reply") ;;
      cli:*) name=${w#cli:/}; pubs+=("rq/${name}Request"); subs+=("rr/${name}Reply") ;;
    esac
  done
  local now until
  now=$(date -u +%Y-%m-%dT%H:%M:%S)
  until=$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)
  cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$enclave">
      <subject_name>CN=$subject</subject_name>
      <validity>
        <not_before>$now</not_before>
        <not_after>$until</not_after>
      </validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>232</max></id_range></domains>
        <publish>
          <topics>
$(xml_topics "${pubs[@]}")
          </topics>
        </publish>
        <subscribe>
          <topics>
$(xml_topics "${subs[@]}")
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
}

serial=1
for enclave in $enclaves; do
  if [[ $enclave == / ]]; then
    edir=$dir/enclaves subject=pioneer_enclave_root up=..
  else
    edir=$dir/enclaves${enclave} subject=pioneer_enclave_${enclave#/} up=../..
    mkdir -p "$edir"
    ln -sf ../governance.p7s "$edir/governance.p7s"
  fi
  ln -sf "$up/public/identity_ca.cert.pem" "$edir/identity_ca.cert.pem"
  ln -sf "$up/public/permissions_ca.cert.pem" "$edir/permissions_ca.cert.pem"
  ssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \
    -keyout "$edir/key.pem" -out "$edir/request.csr" -subj "/CN=$subject" -sha256
  chmod 600 "$edir/key.pem"
  serial=$((serial + 1))
  ssl x509 -req -in "$edir/request.csr" -CA "$pub/identity_ca.cert.pem" \
    -CAkey "$priv/identity_ca.key.pem" -set_serial "$serial" -days "$days" -sha256 \
    -out "$edir/cert.pem"
  rm -f "$edir/request.csr"
  permissions "$enclave" "$subject" > "$edir/permissions.xml"
  sign "$edir/permissions.xml" "$edir/permissions.p7s"
done
rm -f "$dir/.openssl.err"
log "keystore in $dir: enclaves $enclaves"
