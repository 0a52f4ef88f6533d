/* The generated MAVLink 2 C headers (mavgen from pymavlink's common.xml, at build time).
 * One channel: the firmware has one link. */
#ifndef ROVFW_MAVLINK_H
#define ROVFW_MAVLINK_H
#define MAVLINK_COMM_NUM_BUFFERS 1
#include "common/mavlink.h"
#endif
