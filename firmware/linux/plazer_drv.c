// SPDX-License-Identifier: GPL-2.0
/*
 * PLazeR laser-line processor: platform driver and /dev/plazer misc device.
 *
 * The register programming lives in the portable core (firmware/core/libplazer.c, built into this
 * module unchanged); this file only adapts it to the kernel: readl/writel accessors, an interrupt
 * handler plus a completion as the core's wait hook, the ioctl ABI of include/uapi/plazer.h and the
 * frame records of read()/poll().
 *
 * Frames for read().  The frame-done interrupt wakes the PROCESS caller sleeping in the core's
 * wait hook; that caller, still holding the mutex, is where the core has checked DONE and the error
 * flags and where the configuration the results areas belong to is known, so it is the one that
 * publishes the frame (ready_seq) and wakes the readers.  Publishing from the hard handler instead
 * would announce a frame before the core knew whether it failed.  Readers take the mutex to copy,
 * so no frame can start while a record is being read out of the results areas.
 *
 * Camera frames.  While the camera is the frame source (PLAZER_IOC_CAMERA_START) nobody waits in
 * the core: the hard handler silences the line and wakes the IRQ thread, which takes the mutex,
 * acknowledges DONE and the error flags (re-arming the line for the next frame), copies every
 * position into a spare buffer between two reads of FRAME_COUNT and, when the count held still,
 * swaps it with the published one and wakes the readers.  The device keeps committing frames
 * whatever the driver does, so a frame that changed under the copy is dropped and counted rather
 * than delivered mixed with the next; the next one raises its own interrupt.
 *
 * Lifetime: the driver data is reference counted.  Every open file holds a reference, so unbinding
 * the device while a file is open only marks it gone (under the mutex, after which no register is
 * touched); the memory is freed when the last file is closed.
 */
#include <linux/completion.h>
#include <linux/delay.h>
#include <linux/fs.h>
#include <linux/interrupt.h>
#include <linux/io.h>
#include <linux/jiffies.h>
#include <linux/kref.h>
#include <linux/miscdevice.h>
#include <linux/mm.h>
#include <linux/mod_devicetable.h>
#include <linux/module.h>
#include <linux/mutex.h>
#include <linux/of.h>
#include <linux/platform_device.h>
#include <linux/poll.h>
#include <linux/sched.h>
#include <linux/slab.h>
#include <linux/spinlock.h>
#include <linux/uaccess.h>
#include <linux/wait.h>

#include "libplazer.h"
#include "plazer.h"

/* bytes copied from/to user space per step; multiple of 3 and of 2 below */
#define PLAZER_CHUNK 4096
#define PLAZER_CHUNK_PIXELS (PLAZER_CHUNK / 3)
#define PLAZER_DEFAULT_TIMEOUT_MS 1000
#define PLAZER_MAX_TIMEOUT_MS 60000

struct plazer_priv {
	struct kref ref;
	struct device *dev;
	void __iomem *base;
	int irq;
	struct miscdevice misc;
	/* serialises every register sequence; protects everything below */
	struct mutex lock;
	struct plazer_dev core;
	/* unbound: registers are unmapped, refuse everything; read without the mutex by poll */
	bool gone;
	/* what the last finished frame ran with; width 0 = none, also after a failed frame */
	struct plazer_config last;
	struct plazer_status last_st; /* the device's status read just after that frame */
	u32 seq;                     /* frames finished since probe (0 skipped when it wraps) */
	/* seq of what RESULTS and read() return, 0 = none; poll and the wait read it unlocked */
	u32 ready_seq;
	/* last's positions are cam_pos (a camera frame), not the results areas (a host frame) */
	bool last_camera;
	/* the camera is the frame source; the hard handler reads it unlocked */
	bool streaming;
	/* the file that started the camera: its release stops the camera */
	struct plazer_file *cam_owner;
	struct plazer_config cam_cfg; /* what the camera frames run with */
	u16 *cam_pos;                 /* the published camera record's positions, cam_max entries */
	u16 *cam_spare;               /* where the next one is copied to */
	u32 cam_max;                  /* positions of the build's largest record; 0: no camera */
	u32 cam_fc;                   /* FRAME_COUNT of the last camera record (or at the start) */
	u32 cam_pending;              /* ERRORS flags of camera interrupts since the last record */
	u32 cam_errors;               /* CAMERA_STATUS flags seen since the start */
	u32 cam_records;              /* camera records published since the start */
	u32 cam_torn;                 /* camera frames a newer one overwrote during the copy */
	wait_queue_head_t readq;     /* readers and pollers waiting for ready_seq or gone */
	u8 *bounce;                  /* bounce_len bytes between user memory and the core */
	size_t bounce_len;           /* PLAZER_CHUNK, or a whole window's results if more */
	struct completion done;      /* completed by the interrupt handler */
	spinlock_t irq_lock;         /* protects irq_events against the handler */
	/* status bits the handler acknowledged, not yet seen by the core */
	u32 irq_events;
};

struct plazer_file {
	struct plazer_priv *priv;
	/*
	 * Protects cfg and configured against threads sharing this file: PROCESS works on a
	 * snapshot, so a concurrent CONFIGURE can never make the frame disagree with the lengths it
	 * checked.
	 */
	spinlock_t cfg_lock;
	/* this file's configuration, applied at the start of each frame */
	struct plazer_config cfg;
	bool configured;
	/* ready_seq of the last frame read() returned here; written under the device mutex */
	u32 seen;
};

static u32 plazer_read32(void *ctx, u32 offset)
{
	struct plazer_priv *priv = ctx;

	return readl(priv->base + offset);
}

static void plazer_write32(void *ctx, u32 offset, u32 value)
{
	struct plazer_priv *priv = ctx;

	writel(value, priv->base + offset);
}

static int plazer_wait(void *ctx, u32 max_us, u32 *waited_us, u32 *events)
{
	struct plazer_priv *priv = ctx;
	unsigned long t0 = jiffies;
	unsigned long flags;
	long left;

	if (max_us == 0) {
		/* the core only polls (pixel FIFO full): give the pipeline a moment to drain it */
		usleep_range(10, 20);
		*waited_us = 10;
	} else {
		left = wait_for_completion_interruptible_timeout(&priv->done,
								 usecs_to_jiffies(max_us));
		if (left < 0)
			return PLAZER_E_INTR;
		*waited_us = jiffies_to_usecs(jiffies - t0);
	}
	spin_lock_irqsave(&priv->irq_lock, flags);
	*events = priv->irq_events;
	priv->irq_events = 0;
	spin_unlock_irqrestore(&priv->irq_lock, flags);
	return 0;
}

static irqreturn_t plazer_irq(int irq, void *data)
{
	struct plazer_priv *priv = data;
	u32 events = plazer_irq_ack(&priv->core.io);

	if (!events)
		return IRQ_NONE;
	/* a camera frame: nobody waits for it, the thread copies it out under the mutex */
	if (READ_ONCE(priv->streaming))
		return IRQ_WAKE_THREAD;
	spin_lock(&priv->irq_lock);
	priv->irq_events |= events;
	spin_unlock(&priv->irq_lock);
	complete(&priv->done);
	return IRQ_HANDLED;
}

static int plazer_errno(int err)
{
	switch (err) {
	case PLAZER_OK:
		return 0;
	case PLAZER_E_INVAL:
	case PLAZER_E_STATE:
		return -EINVAL;
	case PLAZER_E_NODEV:
	case PLAZER_E_VERSION:
		return -ENODEV;
	case PLAZER_E_TIMEOUT:
		return -ETIMEDOUT;
	case PLAZER_E_BUSY:
		return -EBUSY;
	case PLAZER_E_RANGE:
		return -ERANGE;
	case PLAZER_E_INTR:
		return -ERESTARTSYS;
	case PLAZER_E_NACK:
		return -ENXIO;
	case PLAZER_E_NOTSUP:
		return -EOPNOTSUPP;
	case PLAZER_E_AGAIN:
		return -EAGAIN;
	default:
		return -EIO;
	}
}

static void plazer_release_priv(struct kref *ref)
{
	struct plazer_priv *priv = container_of(ref, struct plazer_priv, ref);

	kvfree(priv->cam_pos);
	kvfree(priv->cam_spare);
	kfree(priv->bounce);
	kfree(priv);
}

static int plazer_open(struct inode *inode, struct file *file)
{
	/*
	 * misc_open() set private_data to our miscdevice and holds misc_mtx, so remove cannot race
	 * us
	 */
	struct plazer_priv *priv = container_of(file->private_data, struct plazer_priv, misc);
	struct plazer_file *pf;

	pf = kzalloc(sizeof(*pf), GFP_KERNEL);
	if (!pf)
		return -ENOMEM;
	spin_lock_init(&pf->cfg_lock);
	kref_get(&priv->ref);
	pf->priv = priv;
	/* a new file waits for the next frame, not for one finished before it existed */
	pf->seen = READ_ONCE(priv->ready_seq);
	file->private_data = pf;
	return nonseekable_open(inode, file);
}

static void plazer_camera_off(struct plazer_priv *priv);

static int plazer_release(struct inode *inode, struct file *file)
{
	struct plazer_file *pf = file->private_data;
	struct plazer_priv *priv = pf->priv;

	/* the camera stops with the file that started it (after an unbind it stopped already) */
	mutex_lock(&priv->lock);
	if (priv->cam_owner == pf) {
		if (!priv->gone)
			plazer_camera_off(priv);
		priv->cam_owner = NULL;
	}
	mutex_unlock(&priv->lock);
	kref_put(&priv->ref, plazer_release_priv);
	kfree(pf);
	return 0;
}

static int plazer_lock(struct plazer_priv *priv, struct file *file)
{
	if (file->f_flags & O_NONBLOCK) {
		if (!mutex_trylock(&priv->lock))
			return -EAGAIN;
	} else if (mutex_lock_interruptible(&priv->lock)) {
		return -ERESTARTSYS;
	}
	if (priv->gone) {
		mutex_unlock(&priv->lock);
		return -ENODEV;
	}
	return 0;
}

static bool plazer_zero(const void *p, size_t n)
{
	return !memchr_inv(p, 0, n);
}

/* An ioctl's argument structure into dst: each begins with the ABI version of its caller */
static int plazer_get_arg(void *dst, const void __user *arg, size_t size)
{
	u32 abi;

	if (copy_from_user(dst, arg, size))
		return -EFAULT;
	memcpy(&abi, dst, sizeof(abi));
	return abi == PLAZER_IOC_ABI_VERSION ? 0 : -EPROTO;
}

static long plazer_ioc_configure(struct plazer_file *pf, void __user *arg)
{
	struct plazer_ioc_config uc;
	struct plazer_config cfg;
	unsigned int i;
	int err;

	err = plazer_get_arg(&uc, arg, sizeof(uc));
	if (err)
		return err;
	if (!plazer_zero(uc.pad0, sizeof(uc.pad0)) ||
	    !plazer_zero(uc.reserved, sizeof(uc.reserved)))
		return -EINVAL;
	if (uc.taps > PLAZER_IOC_MAX_TAPS || uc.windows < 1 || uc.windows > PLAZER_IOC_MAX_WINDOWS)
		return -EINVAL;
	for (i = uc.taps; i < PLAZER_IOC_MAX_TAPS; i++)
		if (uc.coef[i])
			return -EINVAL;
	for (i = uc.windows; i < PLAZER_IOC_MAX_WINDOWS; i++)
		if (uc.win_x0[i] || uc.win_y0[i] || uc.win_x1[i] || uc.win_y1[i] || uc.win_axis[i])
			return -EINVAL;
	memset(&cfg, 0, sizeof(cfg));
	cfg.width = uc.width;
	cfg.height = uc.height;
	cfg.threshold = uc.threshold;
	cfg.min_weight = uc.min_weight;
	for (i = 0; i < 3; i++)
		cfg.channel_weights[i] = uc.channel_weights[i];
	cfg.taps = uc.taps;
	for (i = 0; i < uc.taps; i++)
		cfg.coef[i] = uc.coef[i];
	cfg.shift = uc.shift;
	cfg.weight_mode = uc.weight_mode;
	cfg.segment_mode = uc.segment_mode;
	cfg.n_windows = uc.windows;
	for (i = 0; i < uc.windows; i++) {
		cfg.windows[i].x0 = uc.win_x0[i];
		cfg.windows[i].y0 = uc.win_y0[i];
		cfg.windows[i].x1 = uc.win_x1[i];
		cfg.windows[i].y1 = uc.win_y1[i];
		cfg.windows[i].axis = uc.win_axis[i];
	}
	/* the capabilities read at probe never change, so checking needs no lock */
	err = plazer_errno(plazer_config_check(&pf->priv->core.info, &cfg));
	if (err)
		return err;
	spin_lock(&pf->cfg_lock);
	pf->cfg = cfg;
	pf->configured = true;
	spin_unlock(&pf->cfg_lock);
	return 0;
}

/* Results of a frame run with cfg, in the pipeline's order (see include/uapi/plazer.h) */
static u32 plazer_result_count(const struct plazer_config *cfg)
{
	u32 n, nc, nr, total = 0;

	for (n = 0; n < cfg->n_windows; n++)
		if (!plazer_window_counts(cfg, n, &nc, &nr))
			total += nc + nr;
	return total;
}

/* The windows of a frame run with cfg, as RESULTS and the frame records report them */
static void plazer_report_windows(const struct plazer_config *cfg, u16 *x0, u16 *y0, u16 *x1,
				  u16 *y1, u8 *axis)
{
	unsigned int i;

	for (i = 0; i < PLAZER_IOC_MAX_WINDOWS; i++) {
		const struct plazer_window *w = &cfg->windows[i];
		bool used = i < cfg->n_windows;

		x0[i] = used ? (u16)w->x0 : 0;
		y0[i] = used ? (u16)w->y0 : 0;
		x1[i] = used ? (u16)w->x1 : 0;
		y1[i] = used ? (u16)w->y1 : 0;
		axis[i] = used ? (u8)w->axis : 0;
	}
}

/*
 * The frame just finished with cfg is the one RESULTS and read() return from now on, frames after
 * the last one published (more than one when the device finished frames nobody saw).  Caller holds
 * the mutex.
 */
static void plazer_publish(struct plazer_priv *priv, const struct plazer_config *cfg,
			   const struct plazer_status *st, u32 frames, bool camera)
{
	priv->last = *cfg;
	priv->last_st = *st;
	priv->last_camera = camera;
	priv->seq += frames;
	if (priv->seq == 0)
		priv->seq = 1;
	WRITE_ONCE(priv->ready_seq, priv->seq);
	wake_up_interruptible(&priv->readq);
}

/*
 * The results areas or the core's configuration no longer belong to priv->last (a frame failed
 * after touching them, or a reset): there is nothing to return until the next frame finishes.
 * Caller holds the mutex.
 */
static void plazer_drop_results(struct plazer_priv *priv)
{
	priv->last.width = 0;
	priv->last_camera = false;
	WRITE_ONCE(priv->ready_seq, 0);
}

/*
 * Copy out every position of the last frame, window by window and axis by axis, through the bounce
 * buffer (which holds a whole window axis: see probe).
 */
static int plazer_copy_results(struct plazer_priv *priv, const struct plazer_config *cfg,
			       u16 __user *dst)
{
	u16 *buf = (u16 *)priv->bounce;
	u32 n, nc, nr;
	int err;

	for (n = 0; n < cfg->n_windows; n++) {
		err = plazer_errno(plazer_window_counts(cfg, n, &nc, &nr));
		if (err)
			return err;
		if (nc) {
			err = plazer_errno(plazer_read_window(&priv->core, n, buf, nc, NULL, 0));
			if (err)
				return err;
			if (copy_to_user(dst, buf, nc * sizeof(u16)))
				return -EFAULT;
			dst += nc;
		}
		if (nr) {
			err = plazer_errno(plazer_read_window(&priv->core, n, NULL, 0, buf, nr));
			if (err)
				return err;
			if (copy_to_user(dst, buf, nr * sizeof(u16)))
				return -EFAULT;
			dst += nr;
		}
	}
	return 0;
}

/* The positions of priv->last, wherever they are: a camera record's buffer or the results areas */
static int plazer_copy_last(struct plazer_priv *priv, u16 __user *dst)
{
	u32 n = plazer_result_count(&priv->last);

	if (priv->last_camera)
		return copy_to_user(dst, priv->cam_pos, n * sizeof(u16)) ? -EFAULT : 0;
	/*
	 * the core still holds last's configuration: a frame that changed it either finished (and
	 * became last) or dropped last
	 */
	return plazer_copy_results(priv, &priv->last, dst);
}

static long plazer_ioc_process(struct plazer_file *pf, struct file *file, void __user *arg)
{
	struct plazer_priv *priv = pf->priv;
	struct plazer_ioc_frame fr;
	const u8 __user *src;
	u32 npix, sent, n, nres, timeout_ms;
	struct plazer_status st;
	struct plazer_config cfg;
	bool configured;
	int err, err2;

	err = plazer_get_arg(&fr, arg, sizeof(fr));
	if (err)
		return err;
	if (!plazer_zero(fr.reserved, sizeof(fr.reserved)))
		return -EINVAL;
	spin_lock(&pf->cfg_lock);
	cfg = pf->cfg;
	configured = pf->configured;
	spin_unlock(&pf->cfg_lock);
	if (!configured)
		return -EINVAL;
	npix = cfg.width * cfg.height; /* <= 4096 * 4096: 3 * npix fits 32 bits */
	if (fr.pixels_len != npix * 3 || !fr.pixels)
		return -EINVAL;
	nres = plazer_result_count(&cfg);
	fr.positions_written = nres;
	fr.pos_frac_bits = priv->core.info.pos_frac_bits;
	if (fr.positions && fr.positions_len < nres)
		return copy_to_user(arg, &fr, sizeof(fr)) ? -EFAULT : -ENOSPC;
	if (fr.timeout_ms > PLAZER_MAX_TIMEOUT_MS)
		return -EINVAL;
	timeout_ms = fr.timeout_ms ? fr.timeout_ms : PLAZER_DEFAULT_TIMEOUT_MS;
	src = u64_to_user_ptr(fr.pixels);
	if (!access_ok(src, fr.pixels_len) ||
	    (fr.positions && !access_ok(u64_to_user_ptr(fr.positions), nres * sizeof(u16))))
		return -EFAULT;

	err = plazer_lock(priv, file);
	if (err)
		return err;
	err = -EBUSY;
	if (priv->streaming)
		goto out; /* the device refuses START while the camera is the source */
	err = plazer_errno(plazer_configure(&priv->core, &cfg));
	if (err)
		goto stale;
	reinit_completion(&priv->done);
	err = plazer_errno(plazer_frame_begin(&priv->core));
	if (err)
		goto stale;
	for (sent = 0; sent < npix; sent += n) {
		n = min_t(u32, npix - sent, PLAZER_CHUNK_PIXELS);
		if (copy_from_user(priv->bounce, src + sent * 3, n * 3)) {
			err = -EFAULT;
			goto abort;
		}
		err = plazer_errno(plazer_push_pixels(&priv->core, priv->bounce, n));
		if (err)
			goto abort;
	}
	err = plazer_errno(plazer_frame_end(&priv->core, timeout_ms * 1000));
	if (err)
		goto abort;
	err = plazer_errno(plazer_read_status(&priv->core, &st));
	if (err)
		goto stale;
	/* finished: readers get it even if the copy to this caller faults */
	plazer_publish(priv, &cfg, &st, 1, false);
	if (fr.positions) {
		err = plazer_copy_results(priv, &cfg, u64_to_user_ptr(fr.positions));
		if (err)
			goto out;
	}
	fr.frame_count = st.frame_count;
	fr.cycles = st.cycles;
	mutex_unlock(&priv->lock);
	return copy_to_user(arg, &fr, sizeof(fr)) ? -EFAULT : 0;

abort:
	/* leave the device ready for the next frame whatever went wrong with this one */
	err2 = plazer_abort(&priv->core);
	if (err2)
		dev_warn(priv->dev, "abort after a failed frame: %s\n", plazer_strerror(err2));
stale:
	plazer_drop_results(priv);
out:
	mutex_unlock(&priv->lock);
	return err;
}

static long plazer_ioc_results(struct plazer_file *pf, struct file *file, void __user *arg)
{
	struct plazer_priv *priv = pf->priv;
	const struct plazer_config *last = &priv->last;
	struct plazer_ioc_results rs;
	u32 nres;
	int err;

	err = plazer_get_arg(&rs, arg, sizeof(rs));
	if (err)
		return err;
	if (!plazer_zero(rs.reserved, sizeof(rs.reserved)))
		return -EINVAL;
	err = plazer_lock(priv, file);
	if (err)
		return err;
	err = -EINVAL;
	if (!last->width)
		goto out;
	nres = plazer_result_count(last);
	err = -ENOSPC;
	if (rs.positions && rs.positions_len < nres)
		goto out;
	if (rs.positions) {
		err = plazer_copy_last(priv, u64_to_user_ptr(rs.positions));
		if (err)
			goto out;
	}
	rs.positions_written = nres;
	rs.pos_frac_bits = priv->core.info.pos_frac_bits;
	rs.width = last->width;
	rs.height = last->height;
	plazer_report_windows(last, rs.win_x0, rs.win_y0, rs.win_x1, rs.win_y1, rs.win_axis);
	err = copy_to_user(arg, &rs, sizeof(rs)) ? -EFAULT : 0;
out:
	mutex_unlock(&priv->lock);
	return err;
}

static long plazer_ioc_status(struct plazer_file *pf, struct file *file, void __user *arg)
{
	struct plazer_priv *priv = pf->priv;
	const struct plazer_info *info = &priv->core.info;
	struct plazer_ioc_status us;
	struct plazer_status st;
	int err;

	err = plazer_lock(priv, file);
	if (err)
		return err;
	err = plazer_errno(plazer_read_status(&priv->core, &st));
	mutex_unlock(&priv->lock);
	if (err)
		return err;
	memset(&us, 0, sizeof(us));
	us.abi = PLAZER_IOC_ABI_VERSION;
	us.id = info->id;
	us.version = info->version;
	us.max_width = info->max_width;
	us.max_height = info->max_height;
	us.taps = info->taps;
	us.windows = info->windows;
	us.pos_frac_bits = info->pos_frac_bits;
	us.fifo_depth = info->fifo_depth;
	us.status = st.status;
	us.errors = st.errors;
	us.frame_count = st.frame_count;
	us.cycles = st.cycles;
	us.stall_cycles = st.stall_cycles;
	us.fifo_level = st.fifo_level;
	us.frame_version = PLAZER_FRAME_VERSION;
	us.pipe_caps = info->pipe_caps;
	return copy_to_user(arg, &us, sizeof(us)) ? -EFAULT : 0;
}

static long plazer_ioc_sccb(struct plazer_file *pf, struct file *file, void __user *arg)
{
	struct plazer_priv *priv = pf->priv;
	struct plazer_ioc_sccb sc;
	u32 value = 0;
	int err;

	err = plazer_get_arg(&sc, arg, sizeof(sc));
	if (err)
		return err;
	if (!plazer_zero(sc.pad0, sizeof(sc.pad0)) ||
	    !plazer_zero(sc.reserved, sizeof(sc.reserved)) || sc.wide > 1 ||
	    (sc.op != PLAZER_SCCB_WRITE && sc.op != PLAZER_SCCB_READ))
		return -EINVAL;
	err = plazer_lock(priv, file);
	if (err)
		return err;
	if (sc.op == PLAZER_SCCB_READ)
		err = plazer_sccb_read(&priv->core, sc.device, sc.wide, sc.reg, &value);
	else
		err = plazer_sccb_write(&priv->core, sc.device, sc.wide, sc.reg, sc.value);
	mutex_unlock(&priv->lock);
	err = plazer_errno(err);
	if (err)
		return err;
	if (sc.op == PLAZER_SCCB_READ)
		sc.value = (u8)value;
	return copy_to_user(arg, &sc, sizeof(sc)) ? -EFAULT : 0;
}

/* The camera back to host frames, if it streams.  Caller holds the mutex. */
static void plazer_camera_off(struct plazer_priv *priv)
{
	int err;

	priv->cam_owner = NULL;
	if (!priv->streaming)
		return;
	WRITE_ONCE(priv->streaming, false);
	err = plazer_camera_stop(&priv->core);
	if (err)
		dev_warn(priv->dev, "camera stop: %s\n", plazer_strerror(err));
}

static long plazer_ioc_camera_start(struct plazer_file *pf, struct file *file, void __user *arg)
{
	struct plazer_priv *priv = pf->priv;
	struct plazer_ioc_camera uc;
	struct plazer_camera cam;
	struct plazer_config cfg;
	struct plazer_status st;
	bool configured;
	int err;

	err = plazer_get_arg(&uc, arg, sizeof(uc));
	if (err)
		return err;
	if (uc.pad0 || !plazer_zero(uc.reserved, sizeof(uc.reserved)))
		return -EINVAL;
	memset(&cam, 0, sizeof(cam));
	cam.format = uc.format;
	cam.swap = uc.swap;
	cam.laser = uc.laser;
	/* the packet output is a serial link's; here every frame's results are the records */
	cam.stream = 0;
	err = plazer_errno(plazer_camera_check(&priv->core.info, &cam));
	if (err)
		return err;
	spin_lock(&pf->cfg_lock);
	cfg = pf->cfg;
	configured = pf->configured;
	spin_unlock(&pf->cfg_lock);
	if (!configured)
		return -EINVAL;

	err = plazer_lock(priv, file);
	if (err)
		return err;
	plazer_camera_off(priv);
	err = plazer_errno(plazer_configure(&priv->core, &cfg));
	if (!err)
		err = plazer_errno(plazer_read_status(&priv->core, &st));
	/* camera frames overwrite the results areas: whatever they held is gone */
	plazer_drop_results(priv);
	if (err)
		goto out;
	priv->cam_cfg = cfg;
	priv->cam_fc = st.frame_count;
	priv->cam_pending = 0;
	priv->cam_errors = 0;
	priv->cam_records = 0;
	priv->cam_torn = 0;
	/* before the source switches: the first frame's interrupt must find it */
	WRITE_ONCE(priv->streaming, true);
	err = plazer_errno(plazer_camera_start(&priv->core, &cam));
	if (err)
		WRITE_ONCE(priv->streaming, false);
	else
		priv->cam_owner = pf;
out:
	mutex_unlock(&priv->lock);
	return err;
}

static long plazer_ioc_camera_stop(struct plazer_file *pf, struct file *file)
{
	struct plazer_priv *priv = pf->priv;
	int err;

	if (!priv->core.info.camera)
		return -EOPNOTSUPP;
	err = plazer_lock(priv, file);
	if (err)
		return err;
	WRITE_ONCE(priv->streaming, false);
	priv->cam_owner = NULL;
	err = plazer_errno(plazer_camera_stop(&priv->core));
	mutex_unlock(&priv->lock);
	return err;
}

static long plazer_ioc_camera_status(struct plazer_file *pf, struct file *file, void __user *arg)
{
	struct plazer_priv *priv = pf->priv;
	struct plazer_ioc_camera_status us;
	struct plazer_camera_status cs;
	int err;

	if (!priv->core.info.camera)
		return -EOPNOTSUPP;
	err = plazer_lock(priv, file);
	if (err)
		return err;
	err = plazer_errno(plazer_camera_status(&priv->core, &cs));
	memset(&us, 0, sizeof(us));
	us.abi = PLAZER_IOC_ABI_VERSION;
	us.streaming = priv->streaming;
	us.ctrl = cs.ctrl;
	us.errors = priv->cam_errors | cs.errors;
	us.width = cs.width;
	us.height = cs.height;
	us.period = cs.period;
	us.frames = cs.frames;
	us.dropped = cs.dropped;
	us.records = priv->cam_records;
	us.torn = priv->cam_torn;
	mutex_unlock(&priv->lock);
	if (err)
		return err;
	return copy_to_user(arg, &us, sizeof(us)) ? -EFAULT : 0;
}

/*
 * One camera interrupt: acknowledge it (re-arming the line) and publish the frame it announced,
 * unless a newer frame overwrote it during the copy.  Caller holds the mutex.
 */
static void plazer_camera_frame(struct plazer_priv *priv)
{
	struct plazer_camera_events ev;
	struct plazer_status st;
	u32 n, fc;
	int err;

	err = plazer_camera_ack(&priv->core, &ev);
	if (err)
		return;
	priv->cam_pending |= ev.errors;
	priv->cam_errors |= ev.camera_errors;
	if (!ev.done)
		return; /* an error alone: it goes with the next record */
	err = plazer_read_frame(&priv->core, priv->cam_spare, priv->cam_max, &n, &fc);
	if (err == PLAZER_E_AGAIN) {
		priv->cam_torn++; /* the newer frame's DONE is set: its interrupt follows */
		return;
	}
	if (!err)
		err = plazer_read_status(&priv->core, &st);
	if (err) {
		dev_warn_ratelimited(priv->dev, "camera frame: %s\n", plazer_strerror(err));
		return;
	}
	if (fc == priv->cam_fc)
		return; /* published already: it committed before an earlier copy began */
	swap(priv->cam_pos, priv->cam_spare);
	st.frame_count = fc;
	st.errors = priv->cam_pending;
	priv->cam_pending = 0;
	priv->cam_records++;
	plazer_publish(priv, &priv->cam_cfg, &st, fc - priv->cam_fc, true);
	priv->cam_fc = fc;
}

static irqreturn_t plazer_irq_thread(int irq, void *data)
{
	struct plazer_priv *priv = data;

	mutex_lock(&priv->lock);
	if (priv->streaming && !priv->gone)
		plazer_camera_frame(priv);
	mutex_unlock(&priv->lock);
	return IRQ_HANDLED;
}

static long plazer_ioctl(struct file *file, unsigned int cmd, unsigned long arg)
{
	struct plazer_file *pf = file->private_data;
	struct plazer_priv *priv = pf->priv;
	void __user *uarg = (void __user *)arg;
	u32 mask;
	int err;

	switch (cmd) {
	case PLAZER_IOC_VERSION:
		return put_user((u32)PLAZER_IOC_ABI_VERSION, (u32 __user *)uarg);
	case PLAZER_IOC_ABI1_CONFIGURE:
	case PLAZER_IOC_ABI1_PROCESS:
	case PLAZER_IOC_ABI1_STATUS:
	case PLAZER_IOC_ABI1_RESULTS:
		/* ABI 1 positions were Q10.6 of one whole-frame window: never answer otherwise */
		dev_warn_ratelimited(priv->dev,
				     "%s: ioctl %#x of ABI 1 refused; rebuild against ABI %d\n",
				     current->comm, cmd, PLAZER_IOC_ABI_VERSION);
		return -EPROTO;
	case PLAZER_IOC_CONFIGURE:
		return plazer_ioc_configure(pf, uarg);
	case PLAZER_IOC_PROCESS:
		return plazer_ioc_process(pf, file, uarg);
	case PLAZER_IOC_RESULTS:
		return plazer_ioc_results(pf, file, uarg);
	case PLAZER_IOC_STATUS:
		return plazer_ioc_status(pf, file, uarg);
	case PLAZER_IOC_SCCB:
		return plazer_ioc_sccb(pf, file, uarg);
	case PLAZER_IOC_CAMERA_START:
		return plazer_ioc_camera_start(pf, file, uarg);
	case PLAZER_IOC_CAMERA_STOP:
		return plazer_ioc_camera_stop(pf, file);
	case PLAZER_IOC_CAMERA_STATUS:
		return plazer_ioc_camera_status(pf, file, uarg);
	case PLAZER_IOC_CLEAR_ERRORS:
		if (get_user(mask, (u32 __user *)uarg))
			return -EFAULT;
		err = plazer_lock(priv, file);
		if (err)
			return err;
		err = plazer_errno(plazer_clear_errors(&priv->core, mask));
		mutex_unlock(&priv->lock);
		return err;
	case PLAZER_IOC_RESET:
		err = plazer_lock(priv, file);
		if (err)
			return err;
		err = plazer_errno(plazer_soft_reset(&priv->core));
		WRITE_ONCE(priv->streaming, false); /* the source is back at HOST */
		priv->cam_owner = NULL;
		plazer_drop_results(priv);
		mutex_unlock(&priv->lock);
		return err;
	default:
		return -ENOTTY;
	}
}

/* A frame finished since this file last read one, or the device is gone: read() has an answer */
static bool plazer_readable(const struct plazer_file *pf)
{
	u32 ready = READ_ONCE(pf->priv->ready_seq);

	return READ_ONCE(pf->priv->gone) || (ready && ready != READ_ONCE(pf->seen));
}

/*
 * One whole frame record (include/uapi/plazer.h): the header, then the positions exactly as
 * RESULTS copies them.  Never part of one: a short buffer or a fault leaves the frame waiting.
 */
static ssize_t plazer_read(struct file *file, char __user *buf, size_t len, loff_t *ppos)
{
	struct plazer_file *pf = file->private_data;
	struct plazer_priv *priv = pf->priv;
	const struct plazer_config *last = &priv->last;
	struct plazer_frame_header hdr;
	u32 n, nc, nr, nres, seq;
	size_t size;
	ssize_t ret;
	int err;

	for (;;) {
		err = plazer_lock(priv, file);
		if (err)
			return err;
		seq = priv->ready_seq;
		if (seq && seq != pf->seen)
			break;
		mutex_unlock(&priv->lock);
		if (file->f_flags & O_NONBLOCK)
			return -EAGAIN;
		if (wait_event_interruptible(priv->readq, plazer_readable(pf)))
			return -ERESTARTSYS;
	}
	nres = plazer_result_count(last);
	size = sizeof(hdr) + nres * sizeof(u16);
	ret = -EINVAL;
	if (len < size)
		goto out;
	memset(&hdr, 0, sizeof(hdr));
	hdr.version = PLAZER_FRAME_VERSION;
	hdr.size = size;
	hdr.sequence = seq;
	hdr.frame_count = priv->last_st.frame_count;
	hdr.cycles = priv->last_st.cycles;
	hdr.errors = priv->last_st.errors;
	hdr.positions_written = nres;
	hdr.pos_frac_bits = priv->core.info.pos_frac_bits;
	hdr.width = last->width;
	hdr.height = last->height;
	hdr.windows = last->n_windows;
	hdr.source = priv->last_camera ? PLAZER_FRAME_SOURCE_CAMERA : PLAZER_FRAME_SOURCE_HOST;
	plazer_report_windows(last, hdr.win_x0, hdr.win_y0, hdr.win_x1, hdr.win_y1, hdr.win_axis);
	for (n = 0; n < last->n_windows; n++) {
		if (!plazer_window_counts(last, n, &nc, &nr)) {
			hdr.win_cols[n] = (u16)nc;
			hdr.win_rows[n] = (u16)nr;
		}
	}
	ret = -EFAULT;
	if (copy_to_user(buf, &hdr, sizeof(hdr)))
		goto out;
	ret = plazer_copy_last(priv, (u16 __user *)(buf + sizeof(hdr)));
	if (ret)
		goto out;
	WRITE_ONCE(pf->seen, seq);
	ret = size;
out:
	mutex_unlock(&priv->lock);
	return ret;
}

static __poll_t plazer_poll(struct file *file, poll_table *wait)
{
	struct plazer_file *pf = file->private_data;

	poll_wait(file, &pf->priv->readq, wait);
	if (READ_ONCE(pf->priv->gone))
		return EPOLLERR | EPOLLHUP;
	return plazer_readable(pf) ? EPOLLIN | EPOLLRDNORM : 0;
}

static const struct file_operations plazer_fops = {
	.owner = THIS_MODULE,
	.open = plazer_open,
	.release = plazer_release,
	.read = plazer_read,
	.poll = plazer_poll,
	.unlocked_ioctl = plazer_ioctl,
	/* every structure has the same layout for 32- and 64-bit user space */
	.compat_ioctl = compat_ptr_ioctl,
	.llseek = no_llseek,
};

static int plazer_pdev_probe(struct platform_device *pdev)
{
	struct device *dev = &pdev->dev;
	struct plazer_io io;
	struct plazer_priv *priv;
	struct resource *res;
	int irq, err;

	priv = kzalloc(sizeof(*priv), GFP_KERNEL);
	if (!priv)
		return -ENOMEM;
	kref_init(&priv->ref);
	mutex_init(&priv->lock);
	init_completion(&priv->done);
	spin_lock_init(&priv->irq_lock);
	init_waitqueue_head(&priv->readq);
	priv->dev = dev;

	priv->base = devm_platform_get_and_ioremap_resource(pdev, 0, &res);
	if (IS_ERR(priv->base)) {
		err = PTR_ERR(priv->base);
		goto err_put;
	}
	io.read32 = plazer_read32;
	io.write32 = plazer_write32;
	io.wait = plazer_wait;
	io.ctx = priv;
	err = plazer_probe(&priv->core, &io);
	if (err) {
		dev_err(dev, "no PLazeR core at %pR: %s\n",
			platform_get_resource(pdev, IORESOURCE_MEM, 0), plazer_strerror(err));
		err = plazer_errno(err);
		goto err_put;
	}
	if (resource_size(res) < priv->core.info.addr_bytes) {
		/* results beyond the mapping would read whatever else lies there */
		dev_err(dev, "%pR is smaller than the %ux%u, %u-window core's 0x%x bytes\n", res,
			priv->core.info.max_width, priv->core.info.max_height,
			priv->core.info.windows, priv->core.info.addr_bytes);
		err = -EINVAL;
		goto err_put;
	}
	/* a chunk of pixels, or a whole window axis of positions */
	priv->bounce_len = max_t(size_t, PLAZER_CHUNK,
				 sizeof(u16) * max(priv->core.info.max_width,
						   priv->core.info.max_height));
	err = -ENOMEM;
	priv->bounce = kmalloc(priv->bounce_len, GFP_KERNEL);
	if (!priv->bounce)
		goto err_put;
	if (priv->core.info.camera) {
		/* every window's columns and rows: the largest record a camera frame can make */
		priv->cam_max = priv->core.info.windows *
				(priv->core.info.max_width + priv->core.info.max_height);
		priv->cam_pos = kvmalloc_array(priv->cam_max, sizeof(u16), GFP_KERNEL);
		priv->cam_spare = kvmalloc_array(priv->cam_max, sizeof(u16), GFP_KERNEL);
		if (!priv->cam_pos || !priv->cam_spare)
			goto err_put;
	}

	irq = platform_get_irq(pdev, 0);
	if (irq < 0) {
		err = irq;
		goto err_put;
	}
	/*
	 * Not devm: the handlers use priv, which outlives the binding only while files are open, so
	 * the IRQ must be gone before remove() drops its reference.  The thread serves the camera.
	 */
	err = request_threaded_irq(irq, plazer_irq, plazer_irq_thread, 0, dev_name(dev), priv);
	if (err) {
		dev_err(dev, "cannot request IRQ %d: %d\n", irq, err);
		goto err_put;
	}
	priv->irq = irq;
	err = plazer_errno(plazer_set_irq(&priv->core, 1));
	if (err)
		goto err_irq_off;

	priv->misc.minor = MISC_DYNAMIC_MINOR;
	priv->misc.name = "plazer";
	priv->misc.fops = &plazer_fops;
	priv->misc.parent = dev;
	err = misc_register(&priv->misc);
	if (err)
		goto err_irq_off;
	platform_set_drvdata(pdev, priv);
	dev_info(dev, "PLazeR %u.%u, %ux%u Q%u.%u, %u taps, %u windows, FIFO %u, IRQ %d\n",
		 priv->core.info.version_major, priv->core.info.version_minor,
		 priv->core.info.max_width, priv->core.info.max_height,
		 16u - priv->core.info.pos_frac_bits, priv->core.info.pos_frac_bits,
		 priv->core.info.taps, priv->core.info.windows, priv->core.info.fifo_depth, irq);
	return 0;

err_irq_off:
	plazer_set_irq(&priv->core, 0);
	free_irq(priv->irq, priv);
err_put:
	kref_put(&priv->ref, plazer_release_priv);
	return err;
}

static int plazer_pdev_remove(struct platform_device *pdev)
{
	struct plazer_priv *priv = platform_get_drvdata(pdev);

	/* no new opens after this; files already open keep priv alive but find it gone */
	misc_deregister(&priv->misc);
	mutex_lock(&priv->lock);
	plazer_camera_off(priv);
	plazer_set_irq(&priv->core, 0);
	WRITE_ONCE(priv->gone, true);
	mutex_unlock(&priv->lock);
	/* readers blocked for a frame find the device gone (-ENODEV), pollers get EPOLLHUP */
	wake_up_interruptible(&priv->readq);
	free_irq(priv->irq, priv); /* waits for a running handler and the thread */
	/* devm unmaps the registers after this returns; nothing can reach them any more */
	kref_put(&priv->ref, plazer_release_priv);
	return 0;
}

static const struct of_device_id plazer_of_match[] = {
	{ .compatible = "plazer,laser-line-1.0" },
	{ }
};
MODULE_DEVICE_TABLE(of, plazer_of_match);

static struct platform_driver plazer_driver = {
	.probe = plazer_pdev_probe,
	.remove = plazer_pdev_remove,
	.driver = {
		.name = "plazer",
		.of_match_table = plazer_of_match,
	},
};
module_platform_driver(plazer_driver);

MODULE_DESCRIPTION("PLazeR laser-line processor");
MODULE_AUTHOR("PLazeR contributors");
MODULE_LICENSE("GPL");
