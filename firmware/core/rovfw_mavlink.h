/* The generated MAVLink 2 C headers (mavgen from pymavlink's common.xml, at build time).
 * One channel: the firmware has one link. On AVR the message table (crc_extra and lengths of
 * every common message, ~2.3 KB) stays in flash: rovfw.c supplies mavlink_get_msg_entry. */
#ifndef ROVFW_MAVLINK_H
#define ROVFW_MAVLINK_H
#define MAVLINK_COMM_NUM_BUFFERS 1
#if defined(__AVR__) && !defined(ROVFW_TABLE_IN_FLASH)
#define ROVFW_TABLE_IN_FLASH 1
#endif
#ifdef ROVFW_TABLE_IN_FLASH /* the fuzz build sets it on the host, to fuzz this lookup too */
#include "mavlink_types.h"
#define MAVLINK_GET_MSG_ENTRY
const mavlink_msg_entry_t *mavlink_get_msg_entry(uint32_t msgid);
#endif
#include "common/mavlink.h"
#endif
